//! PNG plots of characterisation results: hysteresis loops, time histories, frequency responses.
//!
//! The module knows nothing about physics: callers hand over named `(x, y)` series grouped into
//! panels, and [`write_png`] lays the panels out in a grid and writes one PNG file.
//!
//! Text is rendered with DejaVu Sans embedded in the binary, so plots look the same on every rig
//! PC and on CI without relying on system fonts.

use std::fmt::Display;
use std::ops::Range;
use std::panic::{self, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::backend::RGBPixel;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, KeyPointWeight, Ranged};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{register_font, FontStyle};

/// One line on a plot.
///
/// Points are taken pairwise from `x` and `y`; surplus values of the longer vector are ignored.
/// Non-finite points (and, on a logarithmic x axis, points with `x <= 0`) are skipped and break
/// the line, so a gap in the data stays visible as a gap.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// Name shown in the legend.
    pub label: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates, one per abscissa.
    pub y: Vec<f64>,
    /// Palette colour to use (`None`: the series' position in the panel). Series that
    /// belong together, such as a measurement and its model prediction, share one.
    pub colour: Option<usize>,
    /// Draw dashed (a model prediction next to a measurement, say).
    pub dashed: bool,
    /// Line width in pixels at the reference size (`None`: the default, 2); wide
    /// vertical strokes make a bar chart.
    pub line_width_px: Option<u32>,
}

/// One panel (sub-plot) with axes and several series.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    /// Title above the panel.
    pub title: String,
    /// Description of the x axis, including the unit.
    pub x_label: String,
    /// Description of the y axis, including the unit.
    pub y_label: String,
    /// Lines drawn in this panel, each in its own colour.
    pub series: Vec<Series>,
    /// Draw the x axis logarithmically (frequency responses); only points with `x > 0` are shown.
    pub log_x: bool,
}

/// Failure to draw or write a plot.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The figure could not be drawn or the PNG could not be written.
    #[error("cannot draw plot {path}: {message}")]
    Draw {
        /// File that was to be written.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// Draws panels in a grid (`columns` wide, rows as needed) under a figure title and writes a PNG.
///
/// `columns` is clamped to `1..=panels.len()` so that a figure never has empty columns. An empty
/// `figure_title` leaves out the title line. Axis ranges follow the data with a 5 % margin; a
/// panel without plottable points is drawn with empty axes and a "no data" note.
///
/// The file is only written once the whole figure has been drawn, so a failure never leaves a
/// half-drawn PNG behind.
///
/// # Errors
///
/// [`PlotError::Draw`] if `path` does not end in `.png`, if the image size is zero or
/// unreasonably large, if drawing fails, or if the file cannot be written.
pub fn write_png(
    path: &Path,
    figure_title: &str,
    panels: &[Panel],
    columns: usize,
    width_px: u32,
    height_px: u32,
) -> Result<(), PlotError> {
    let error = |message: String| PlotError::Draw {
        path: path.to_path_buf(),
        message,
    };
    check_size(width_px, height_px).map_err(error)?;
    // The encoder picks the image format from the extension: anything else would silently
    // write JPEG or BMP data, or fail only after all the drawing.
    if !path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"))
    {
        return Err(error("the file name must end in .png".to_string()));
    }
    ensure_font().map_err(error)?;

    // Plotting is a report side-job: a bug in it (or in plotters) must surface as an error for
    // this one file, never take the rig process down.
    let drawn = panic::catch_unwind(AssertUnwindSafe(|| {
        render(figure_title, panels, columns, width_px, height_px)
    }))
    .unwrap_or_else(|payload| {
        Err(format!(
            "internal plotting error: {}",
            panic_text(&*payload)
        ))
    });
    let pixels = drawn.map_err(error)?;

    let mut file = BitMapBackend::new(path, (width_px, height_px));
    file.blit_bitmap((0, 0), (width_px, height_px), &pixels)
        .map_err(|e| error(e.to_string()))?;
    file.present().map_err(|e| error(e.to_string()))
}

/// Font family the embedded font is registered under; it is also plotters' default family, so
/// text styled anywhere in plotters finds the font.
const FONT_FAMILY: &str = "sans-serif";
static FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Limits keep the pixel buffer allocation sane (and its size arithmetic in plotters, which is
/// done in `u32`, from overflowing).
const MAX_SIDE_PX: u32 = 16_384;
const MAX_PIXELS: u64 = 64 * 1024 * 1024;

/// Values beyond this are treated like non-finite ones: axis arithmetic on them (span, margin)
/// would overflow to infinity.
const MAX_MAGNITUDE: f64 = 1e300;

/// Relative axis margin around the data, so extreme points do not sit on the frame.
const MARGIN: f64 = 0.05;

/// Tableau 10: a qualitative palette designed so that ten line colours stay distinguishable,
/// without the garish pure hues of the plotters defaults.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

const TEXT_COLOUR: RGBColor = RGBColor(20, 20, 20);
const TICK_TEXT_COLOUR: RGBColor = RGBColor(50, 50, 50);
const AXIS_COLOUR: RGBColor = RGBColor(60, 60, 60);
const GRID_COLOUR: RGBColor = RGBColor(218, 218, 218);
const FINE_GRID_COLOUR: RGBColor = RGBColor(240, 240, 240);
const LEGEND_BORDER_COLOUR: RGBColor = RGBColor(160, 160, 160);
const LINE_WIDTH: u32 = 2;

fn check_size(width_px: u32, height_px: u32) -> Result<(), String> {
    if width_px == 0 || height_px == 0 {
        return Err(format!(
            "image size {width_px}x{height_px} px has a zero side"
        ));
    }
    if width_px > MAX_SIDE_PX
        || height_px > MAX_SIDE_PX
        || u64::from(width_px) * u64::from(height_px) > MAX_PIXELS
    {
        return Err(format!(
            "image size {width_px}x{height_px} px is too large (at most {MAX_SIDE_PX} px a side \
             and {MAX_PIXELS} pixels)"
        ));
    }
    Ok(())
}

/// Registers the embedded font once per process; plotters keeps fonts in a global table.
fn ensure_font() -> Result<(), String> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            register_font(FONT_FAMILY, FontStyle::Normal, FONT_BYTES)
                .map_err(|_| "the embedded DejaVu Sans font cannot be parsed".to_string())
        })
        .clone()
}

fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".to_string()
    }
}

fn text<E: Display>(e: E) -> String {
    e.to_string()
}

/// Font sizes in pixels, shrunk together for small panels so that labels still fit.
#[derive(Debug, Clone, Copy)]
struct Fonts {
    figure_title: f64,
    panel_title: f64,
    axis: f64,
    tick: f64,
    legend: f64,
    scale: f64,
}

impl Fonts {
    fn scaled(scale: f64) -> Self {
        Self {
            figure_title: 28.0 * scale,
            panel_title: 22.0 * scale,
            axis: 18.0 * scale,
            tick: 16.0 * scale,
            legend: 16.0 * scale,
            scale,
        }
    }

    /// Pixel length scaled like the fonts.
    fn px(&self, base: f64) -> i32 {
        (base * self.scale).round() as i32
    }
}

fn style(size: f64, colour: RGBColor) -> TextStyle<'static> {
    TextStyle {
        font: FontDesc::new(FontFamily::Name(FONT_FAMILY), size, FontStyle::Normal),
        color: colour.to_backend_color(),
        pos: Pos::default(),
    }
}

fn render(
    figure_title: &str,
    panels: &[Panel],
    columns: usize,
    width_px: u32,
    height_px: u32,
) -> Result<Vec<u8>, String> {
    let mut pixels = vec![255u8; width_px as usize * height_px as usize * 3];
    {
        let root =
            BitMapBackend::<RGBPixel>::with_buffer_and_format(&mut pixels, (width_px, height_px))
                .map_err(text)?
                .into_drawing_area();
        root.fill(&WHITE).map_err(text)?;

        let columns = columns.clamp(1, panels.len().max(1));
        let rows = panels.len().div_ceil(columns).max(1);
        let cell_w = f64::from(width_px) / columns as f64;
        let cell_h = f64::from(height_px) / rows as f64;
        let fonts = Fonts::scaled((cell_w / 520.0).min(cell_h / 400.0).clamp(0.6, 1.0));

        let body = draw_figure_title(&root, figure_title, &fonts)?;
        let cells = body.split_evenly((rows, columns));
        for (panel, cell) in panels.iter().zip(&cells) {
            draw_panel(cell, panel, &fonts)?;
        }
        root.present().map_err(text)?;
    }
    Ok(pixels)
}

/// Shortens `s` with an ellipsis so that it fits into `max_width` pixels.
fn fit_text<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    s: &str,
    style: &TextStyle,
    max_width: i32,
) -> String {
    let width = |t: &str| {
        area.estimate_text_size(t, style)
            .map_or(i32::MAX, |(w, _)| i32::try_from(w).unwrap_or(i32::MAX))
    };
    if width(s) <= max_width {
        return s.to_string();
    }
    // Titles are short; the cap keeps the quadratic search bounded for pathological input.
    let mut chars: Vec<char> = s.chars().take(300).collect();
    while chars.pop().is_some() {
        let candidate: String = chars.iter().chain(std::iter::once(&'…')).collect();
        if width(&candidate) <= max_width {
            return candidate;
        }
    }
    String::new()
}

fn text_size<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    s: &str,
    style: &TextStyle,
) -> (i32, i32) {
    area.estimate_text_size(s, style)
        .map_or((0, 0), |(w, h)| (to_i32(w), to_i32(h)))
}

fn to_i32(v: u32) -> i32 {
    i32::try_from(v).unwrap_or(i32::MAX)
}

/// Draws a centred title line and returns the area below it.
fn draw_title<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    style: &TextStyle,
    pad: i32,
) -> Result<DrawingArea<DB, Shift>, String> {
    let title = title.trim();
    if title.is_empty() {
        return Ok(area.clone());
    }
    let (w, _) = area.dim_in_pixel();
    let w = to_i32(w);
    let title = fit_text(area, title, style, w - 2 * pad);
    let (_, h) = text_size(area, &title, style);
    area.draw_text(
        &title,
        &style.pos(Pos::new(HPos::Center, VPos::Top)),
        (w / 2, pad + h / 5),
    )
    .map_err(text)?;
    Ok(area.split_vertically(h + 2 * pad).1)
}

fn draw_figure_title<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    fonts: &Fonts,
) -> Result<DrawingArea<DB, Shift>, String> {
    draw_title(
        root,
        title,
        &style(fonts.figure_title, TEXT_COLOUR),
        fonts.px(10.0),
    )
}

/// Connected runs of plottable points of one series; a skipped point ends a run.
fn split_runs(series: &Series, log_x: bool) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut run = Vec::new();
    for (&x, &y) in series.x.iter().zip(&series.y) {
        let plottable = x.is_finite()
            && y.is_finite()
            && x.abs() <= MAX_MAGNITUDE
            && y.abs() <= MAX_MAGNITUDE
            && (!log_x || x > 0.0);
        if plottable {
            run.push((x, y));
        } else if !run.is_empty() {
            runs.push(std::mem::take(&mut run));
        }
    }
    if !run.is_empty() {
        runs.push(run);
    }
    runs
}

/// Axis limits around `[lo, hi]` with a margin; a (near-)zero span is padded so that the axis
/// stays usable and its tick arithmetic stays well-conditioned.
fn padded_range(bounds: Option<(f64, f64)>, empty: (f64, f64)) -> (f64, f64) {
    let Some((lo, hi)) = bounds else {
        return empty;
    };
    let magnitude = lo.abs().max(hi.abs());
    let span = hi - lo;
    if span <= magnitude * 1e-9 || span < 1e-300 {
        let centre = 0.5 * (lo + hi);
        let pad = if centre.abs() > 1e-300 {
            (centre.abs() * MARGIN).max(1e-300)
        } else {
            1.0
        };
        (centre - pad, centre + pad)
    } else {
        (lo - MARGIN * span, hi + MARGIN * span)
    }
}

fn bounds(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Scale {
    Linear,
    Log10,
}

/// How tick labels of one axis are written; chosen from the tick step so that labels show the
/// digits the step needs and no floating-point noise.
#[derive(Debug, Clone, Copy, PartialEq)]
enum TickFormat {
    Fixed(usize),
    Scientific(usize),
    /// Shortest exact form, for the 1-2-5 values of logarithmic axes.
    General,
}

impl TickFormat {
    fn linear(step: f64, magnitude: f64) -> Self {
        let step_exp = step.log10().floor();
        if magnitude >= 1e6 || (magnitude > 0.0 && magnitude < 1e-3) {
            let digits = (magnitude.log10().floor() - step_exp).clamp(0.0, 12.0);
            TickFormat::Scientific(digits as usize)
        } else {
            TickFormat::Fixed((-step_exp).clamp(0.0, 12.0) as usize)
        }
    }

    fn format(self, v: f64) -> String {
        // Adding zero turns -0 into 0, so the origin is never labelled "-0".
        let v = v + 0.0;
        if v == 0.0 {
            return "0".to_string();
        }
        match self {
            TickFormat::Fixed(decimals) => {
                let s = format!("{v:.decimals$}");
                if s.trim_start_matches('-')
                    .chars()
                    .all(|c| c == '0' || c == '.')
                {
                    "0".to_string()
                } else {
                    s
                }
            }
            TickFormat::Scientific(decimals) => {
                // "1e299" and "5e298" read better than "1.0e299" and "5.0e298".
                let s = format!("{v:.decimals$e}");
                match s.split_once('e') {
                    Some((mantissa, exp)) if mantissa.contains('.') => {
                        let mantissa = mantissa.trim_end_matches('0').trim_end_matches('.');
                        format!("{mantissa}e{exp}")
                    }
                    _ => s,
                }
            }
            TickFormat::General => {
                if (1e-4..1e6).contains(&v.abs()) {
                    format!("{v}")
                } else {
                    format!("{v:e}")
                }
            }
        }
    }
}

/// `m · 10^exp`, computed so that decimal tick values are the nearest doubles (0.3, not
/// 0.30000000000000004).
fn decimal(m: f64, exp: i32) -> f64 {
    if exp >= 0 {
        m * 10f64.powi(exp)
    } else {
        m / 10f64.powi(-exp)
    }
}

/// Ticks at multiples of a 1-2-5 step, at most `max_n` of them. Returns the ticks and the step
/// as `(mantissa, exponent)`.
fn linear_ticks(lo: f64, hi: f64, max_n: usize) -> Option<(Vec<f64>, (f64, i32))> {
    let span = hi - lo;
    // NaN is not finite either, so this also rejects NaN limits.
    if max_n == 0 || !span.is_finite() || span <= 0.0 {
        return None;
    }
    let raw = span / max_n as f64;
    let mut exp = raw.log10().floor() as i32 - 1;
    let mantissas = [1.0, 2.0, 5.0];
    // Each round grows the step by at most 2.5; 60 rounds cover any finite ratio met here.
    for round in 0..60 {
        let m = mantissas[round % 3];
        if round > 0 && round % 3 == 0 {
            exp += 1;
        }
        let step = decimal(m, exp);
        if step < raw * 0.999 {
            continue;
        }
        let first = (lo / step).ceil();
        let last = (hi / step).floor();
        if !(first.is_finite() && last.is_finite()) || last - first + 1.0 > max_n as f64 {
            continue;
        }
        let (first, last) = (first as i64, last as i64);
        let ticks = (first..=last).map(|i| decimal(i as f64 * m, exp)).collect();
        return Some((ticks, (m, exp)));
    }
    None
}

/// The data range of one axis and how it is scaled; implements plotters' [`Ranged`] so that
/// plotters draws grid lines and tick labels where this module decides (nice 1-2-5 values, also
/// on logarithmic axes, where plotters' own choice leaves narrow ranges without labels).
#[derive(Debug, Clone, Copy)]
struct Axis {
    scale: Scale,
    lo: f64,
    hi: f64,
}

impl Axis {
    fn from_values(values: impl Iterator<Item = f64>, scale: Scale) -> Self {
        match scale {
            Scale::Linear => {
                let (lo, hi) = padded_range(bounds(values), (0.0, 1.0));
                Axis { scale, lo, hi }
            }
            Scale::Log10 => {
                // Margins and padding act on decades, so they look the same at any frequency.
                let logs = values.map(f64::log10);
                let (lo, hi) = match bounds(logs) {
                    None => (0.0, 1.0),
                    Some((lo, hi)) if hi - lo < 1e-9 => (lo - 0.1, hi + 0.1),
                    Some((lo, hi)) => (lo - MARGIN * (hi - lo), hi + MARGIN * (hi - lo)),
                };
                Axis {
                    scale,
                    lo: 10f64.powf(lo),
                    hi: 10f64.powf(hi),
                }
            }
        }
    }

    fn fraction(&self, v: f64) -> f64 {
        match self.scale {
            Scale::Linear => (v - self.lo) / (self.hi - self.lo),
            Scale::Log10 => (v.log10() - self.lo.log10()) / (self.hi.log10() - self.lo.log10()),
        }
    }

    /// Labelled ticks (at most `max_n`) and how to write them.
    fn ticks(&self, max_n: usize) -> (Vec<f64>, TickFormat) {
        if self.scale == Scale::Log10 {
            if let Some(ticks) = self.decade_ticks(max_n) {
                return (ticks, TickFormat::General);
            }
        }
        self.linear_ticks(max_n)
    }

    fn linear_ticks(&self, max_n: usize) -> (Vec<f64>, TickFormat) {
        match linear_ticks(self.lo, self.hi, max_n) {
            Some((ticks, (m, exp))) => {
                let magnitude = self.lo.abs().max(self.hi.abs());
                (ticks, TickFormat::linear(decimal(m, exp), magnitude))
            }
            None => (Vec::new(), TickFormat::General),
        }
    }

    /// Ticks at `m · 10^k` for the mantissas in `set`, on every `stride`-th decade.
    fn log_ticks(&self, set: &[f64], stride: i32) -> Vec<f64> {
        let k0 = self.lo.log10().floor() as i32;
        let k1 = self.hi.log10().ceil() as i32;
        let (lo, hi) = (self.lo * (1.0 - 1e-12), self.hi * (1.0 + 1e-12));
        (k0..=k1)
            .filter(|k| k.rem_euclid(stride) == 0)
            .flat_map(|k| set.iter().map(move |&m| decimal(m, k)))
            .filter(|v| (lo..=hi).contains(v))
            .collect()
    }

    /// Densest 1-2-5 style set of logarithmic ticks with 2 to `max_n` members, if any.
    fn decade_ticks(&self, max_n: usize) -> Option<Vec<f64>> {
        const ALL: [f64; 9] = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0];
        let sets: [&[f64]; 4] = [&ALL, &[1.0, 2.0, 5.0], &[1.0, 3.0], &[1.0]];
        for set in sets {
            let ticks = self.log_ticks(set, 1);
            if ticks.len() <= max_n {
                // Sparser sets would have even fewer ticks.
                return (ticks.len() >= 2).then_some(ticks);
            }
        }
        for stride in [2, 3, 5, 10, 20, 50, 100, 200, 500] {
            let ticks = self.log_ticks(&[1.0], stride);
            if ticks.len() <= max_n {
                return (ticks.len() >= 2).then_some(ticks);
            }
        }
        None
    }

    /// Unlabelled fine grid lines between the labelled ticks.
    fn fine_ticks(&self, n_labels: usize, max_n: usize) -> Vec<f64> {
        if self.scale == Scale::Log10 && self.decade_ticks(n_labels).is_some() {
            const ALL: [f64; 9] = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0];
            let fine = self.log_ticks(&ALL, 1);
            return if fine.len() <= max_n {
                fine
            } else {
                Vec::new()
            };
        }
        let Some((_, (m, exp))) = linear_ticks(self.lo, self.hi, n_labels) else {
            return Vec::new();
        };
        // Subdivide the 1-2-5 step into round sub-steps: 1 -> 0.2, 2 -> 0.5, 5 -> 1.
        let (sub_m, sub_exp) = match m as u8 {
            1 => (2.0, exp - 1),
            2 => (5.0, exp - 1),
            _ => (1.0, exp),
        };
        let step = decimal(sub_m, sub_exp);
        let first = (self.lo / step).ceil();
        let last = (self.hi / step).floor();
        if !(first.is_finite() && last.is_finite()) || last - first + 1.0 > max_n as f64 {
            return Vec::new();
        }
        (first as i64..=last as i64)
            .map(|i| decimal(i as f64 * sub_m, sub_exp))
            .collect()
    }
}

impl Ranged for Axis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let t = self.fraction(*value);
        if !t.is_finite() {
            return limit.0;
        }
        let t = t.clamp(-100.0, 100.0);
        (f64::from(limit.0) + t * f64::from(limit.1 - limit.0)).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        match hint.weight() {
            KeyPointWeight::Bold => self.ticks(hint.max_num_points()).0,
            KeyPointWeight::Any => self.fine_ticks(hint.bold_points(), hint.max_num_points()),
        }
    }

    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

/// Largest tick count (2 to 10) whose labels fit next to each other along `length_px`.
fn tick_count<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    axis: &Axis,
    length_px: i32,
    horizontal: bool,
    tick_style: &TextStyle,
    fonts: &Fonts,
) -> usize {
    let (per_label, gap) = if horizontal { (95.0, 14) } else { (48.0, 0) };
    let max_n = (f64::from(length_px.max(0)) / (per_label * fonts.scale)) as usize;
    for n in (2..=max_n.clamp(2, 10)).rev() {
        let (ticks, format) = axis.ticks(n);
        let needed: i32 = ticks
            .iter()
            .map(|&v| {
                let (w, h) = text_size(area, &format.format(v), tick_style);
                if horizontal {
                    w + gap
                } else {
                    h * 8 / 5
                }
            })
            .max()
            .unwrap_or(0)
            .saturating_mul(i32::try_from(ticks.len()).unwrap_or(i32::MAX));
        if needed <= length_px {
            return n;
        }
    }
    2
}

/// A legend: its entries and box size in pixels.
struct Legend {
    /// Label, colour, dashed, line width (px).
    entries: Vec<(String, RGBColor, bool, u32)>,
    width: i32,
    height: i32,
    row_height: i32,
    pad: i32,
    sample: i32,
    gap: i32,
}

impl Legend {
    fn new<DB: DrawingBackend>(
        area: &DrawingArea<DB, Shift>,
        series: &[Series],
        style: &TextStyle,
        fonts: &Fonts,
        max_text_width: i32,
    ) -> Option<Self> {
        if series.len() < 2 {
            return None;
        }
        let entries: Vec<_> = series
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let (colour, dashed) = series_look(i, s);
                (
                    fit_text(area, s.label.trim(), style, max_text_width),
                    colour,
                    dashed,
                    s.line_width_px.unwrap_or(LINE_WIDTH),
                )
            })
            .collect();
        let text_width = entries
            .iter()
            .map(|(label, ..)| text_size(area, label, style).0)
            .max()
            .unwrap_or(0);
        let (pad, sample, gap) = (fonts.px(8.0), fonts.px(30.0), fonts.px(8.0));
        let row_height = (fonts.legend * 1.35).round() as i32;
        let rows = i32::try_from(entries.len()).unwrap_or(i32::MAX);
        Some(Self {
            width: pad + sample + gap + text_width + pad,
            height: pad
                .saturating_add(rows.saturating_mul(row_height))
                .saturating_add(pad),
            entries,
            row_height,
            pad,
            sample,
            gap,
        })
    }

    /// Draws the legend with its top-left corner at `origin` (coordinates of `area`).
    fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        origin: (i32, i32),
        style: &TextStyle,
    ) -> Result<(), String> {
        let (x0, y0) = origin;
        let corner = (x0 + self.width, y0 + self.height);
        area.draw(&Rectangle::new([origin, corner], WHITE.mix(0.92).filled()))
            .map_err(text)?;
        area.draw(&Rectangle::new([origin, corner], LEGEND_BORDER_COLOUR))
            .map_err(text)?;
        // Each entry drawn as its series is (a thin line in the plot, a thin one here).
        let line_style = |colour: RGBColor, width: u32| ShapeStyle {
            color: colour.to_rgba(),
            filled: false,
            stroke_width: width,
        };
        for (row, (label, colour, dashed, width)) in (0..).zip(&self.entries) {
            let yc = y0 + self.pad + row * self.row_height + self.row_height / 2;
            let xs = x0 + self.pad;
            let xe = xs + self.sample;
            if *dashed {
                let third = self.sample / 3;
                for (a, b) in [(xs, xs + third), (xe - third, xe)] {
                    area.draw(&PathElement::new(
                        vec![(a, yc), (b, yc)],
                        line_style(*colour, *width),
                    ))
                    .map_err(text)?;
                }
            } else {
                area.draw(&PathElement::new(
                    vec![(xs, yc), (xe, yc)],
                    line_style(*colour, *width),
                ))
                .map_err(text)?;
            }
            // The embedded font sits a little high in its layout box; nudge it onto the line.
            let nudge = (self.row_height / 8).max(1);
            area.draw(&Text::new(
                label.clone(),
                (xe + self.gap, yc + nudge),
                style.pos(Pos::new(HPos::Left, VPos::Center)),
            ))
            .map_err(text)?;
        }
        Ok(())
    }
}

/// Colour and dash of the `index`-th series: its own choice if it made one, otherwise colours
/// cycle through the palette, and from the eleventh series on lines are dashed so that series
/// sharing a colour stay apart.
fn series_look(index: usize, series: &Series) -> (RGBColor, bool) {
    match series.colour {
        Some(c) => (PALETTE[c % PALETTE.len()], series.dashed),
        None => (
            PALETTE[index % PALETTE.len()],
            series.dashed || index >= PALETTE.len(),
        ),
    }
}

/// Whether the segment `a`-`b` touches the rectangle (Liang–Barsky clipping).
fn segment_hits_rect(a: (f64, f64), b: (f64, f64), rect: (f64, f64, f64, f64)) -> bool {
    let (x0, y0, x1, y1) = rect;
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let mut t0 = 0.0_f64;
    let mut t1 = 1.0_f64;
    for (p, q) in [
        (-dx, a.0 - x0),
        (dx, x1 - a.0),
        (-dy, a.1 - y0),
        (dy, y1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return false;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

type PanelChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<Axis, Axis>>;

/// Finds a corner of the plotting area where a `width` x `height` legend covers no data.
/// Returns its top-left corner in backend pixels.
fn free_corner<DB: DrawingBackend>(
    chart: &PanelChart<'_, DB>,
    runs: &[Vec<Vec<(f64, f64)>>],
    width: i32,
    height: i32,
    inset: i32,
) -> Option<(i32, i32)> {
    let (xr, yr) = chart.plotting_area().get_pixel_range();
    if xr.end - xr.start < width + 2 * inset || yr.end - yr.start < height + 2 * inset {
        return None;
    }
    let right = xr.end - inset - width;
    let bottom = yr.end - inset - height;
    let left = xr.start + inset;
    let top = yr.start + inset;
    let pixels: Vec<Vec<(f64, f64)>> = runs
        .iter()
        .flatten()
        .map(|run| {
            run.iter()
                .map(|p| {
                    let (x, y) = chart.backend_coord(p);
                    (f64::from(x), f64::from(y))
                })
                .collect()
        })
        .collect();
    // Lines are 2 px wide and single points are drawn as dots: keep a few pixels of clearance.
    let clearance = 4.0;
    [(right, top), (left, top), (right, bottom), (left, bottom)]
        .into_iter()
        .find(|&(x, y)| {
            let rect = (
                f64::from(x) - clearance,
                f64::from(y) - clearance,
                f64::from(x + width) + clearance,
                f64::from(y + height) + clearance,
            );
            !pixels.iter().any(|run| match run.as_slice() {
                [p] => segment_hits_rect(*p, *p, rect),
                run => run.windows(2).any(|w| segment_hits_rect(w[0], w[1], rect)),
            })
        })
}

fn draw_panel<DB: DrawingBackend>(
    cell: &DrawingArea<DB, Shift>,
    panel: &Panel,
    fonts: &Fonts,
) -> Result<(), String> {
    let pad = fonts.px(6.0);
    let area = draw_title(
        cell,
        &panel.title,
        &style(fonts.panel_title, TEXT_COLOUR),
        pad,
    )?;
    let (area_w, area_h) = area.dim_in_pixel();
    let (area_w, area_h) = (to_i32(area_w), to_i32(area_h));

    let runs: Vec<Vec<Vec<(f64, f64)>>> = panel
        .series
        .iter()
        .map(|s| split_runs(s, panel.log_x))
        .collect();
    let points = || runs.iter().flatten().flatten();
    let x_scale = if panel.log_x {
        Scale::Log10
    } else {
        Scale::Linear
    };
    let x_axis = Axis::from_values(points().map(|p| p.0), x_scale);
    let y_axis = Axis::from_values(points().map(|p| p.1), Scale::Linear);

    let tick_style = style(fonts.tick, TICK_TEXT_COLOUR);
    let desc_style = style(fonts.axis, TEXT_COLOUR);
    let legend_style = style(fonts.legend, TEXT_COLOUR);
    let (_, tick_h) = text_size(&area, "0123456789", &tick_style);
    let (_, desc_h) = text_size(&area, "Ag", &desc_style);
    let x_desc = panel.x_label.trim();
    let y_desc = panel.y_label.trim();

    // Room for the half-height of the top tick label and half-width of the right-most one.
    let margin_top = tick_h / 2 + pad;
    let margin_right = fonts.px(28.0);
    let margin_left = pad;
    let margin_bottom = pad;
    // plotters puts tick labels twice the tick length (5 px) away from the axis.
    let label_dist = 10;
    let desc_gap = fonts.px(8.0);
    let x_area = label_dist
        + tick_h
        + if x_desc.is_empty() {
            0
        } else {
            desc_gap + desc_h
        };
    let plot_h = area_h - margin_top - margin_bottom - x_area;

    let n_y = tick_count(&area, &y_axis, plot_h, false, &tick_style, fonts);
    let (y_ticks, y_format) = y_axis.ticks(n_y);
    let y_tick_w = y_ticks
        .iter()
        .map(|&v| text_size(&area, &y_format.format(v), &tick_style).0)
        .max()
        .unwrap_or(0);
    let y_area = label_dist
        + y_tick_w
        + if y_desc.is_empty() {
            0
        } else {
            desc_gap + desc_h
        };

    let legend = Legend::new(&area, &panel.series, &legend_style, fonts, area_w * 2 / 5);
    let build = |extra_right: i32| {
        ChartBuilder::on(&area)
            .margin_top(margin_top.max(0))
            .margin_right((margin_right + extra_right).max(0))
            .margin_left(margin_left.max(0))
            .margin_bottom(margin_bottom.max(0))
            .x_label_area_size(x_area.max(0))
            .y_label_area_size(y_area.max(0))
            .build_cartesian_2d(x_axis, y_axis)
            .map_err(text)
    };
    let inset = fonts.px(10.0);
    let mut chart = build(0)?;
    let mut legend_at = None;
    if let Some(legend) = &legend {
        legend_at = free_corner(&chart, &runs, legend.width, legend.height, inset);
        if legend_at.is_none() {
            // Every corner would hide data: put the legend beside the plot instead.
            let beside = legend.width + inset;
            chart = build(beside)?;
            let (xr, yr) = chart.plotting_area().get_pixel_range();
            legend_at = Some((xr.end + inset, yr.start));
        }
    }

    let (xr, yr) = chart.plotting_area().get_pixel_range();
    let n_x = tick_count(&area, &x_axis, xr.end - xr.start, true, &tick_style, fonts);
    let (_, x_format) = x_axis.ticks(n_x);
    let format_x = move |v: &f64| x_format.format(*v);
    let format_y = move |v: &f64| y_format.format(*v);
    let x_desc = fit_text(&area, x_desc, &desc_style, xr.end - xr.start);
    let y_desc = fit_text(&area, y_desc, &desc_style, yr.end - yr.start);

    let mut mesh = chart.configure_mesh();
    mesh.x_labels(n_x)
        .y_labels(n_y)
        .x_label_formatter(&format_x)
        .y_label_formatter(&format_y)
        .x_label_style(tick_style.clone())
        .y_label_style(tick_style.clone())
        .axis_desc_style(desc_style.clone())
        .bold_line_style(GRID_COLOUR)
        .light_line_style(FINE_GRID_COLOUR)
        .axis_style(AXIS_COLOUR);
    if !x_desc.is_empty() {
        mesh.x_desc(x_desc);
    }
    if !y_desc.is_empty() {
        mesh.y_desc(y_desc);
    }
    mesh.draw().map_err(text)?;

    // A frame closes the plot on the top and right, where plotters draws no axis.
    let frame = [
        (x_axis.lo, y_axis.hi),
        (x_axis.hi, y_axis.hi),
        (x_axis.hi, y_axis.lo),
    ];
    chart
        .draw_series(std::iter::once(PathElement::new(frame, AXIS_COLOUR)))
        .map_err(text)?;

    for (index, (series_runs, s)) in runs.iter().zip(&panel.series).enumerate() {
        let (colour, dashed) = series_look(index, s);
        let line = ShapeStyle {
            color: colour.to_rgba(),
            filled: false,
            stroke_width: s.line_width_px.unwrap_or(LINE_WIDTH),
        };
        for run in series_runs {
            let Some(&start) = run.first() else {
                continue;
            };
            let first = chart.backend_coord(&start);
            if run.iter().all(|p| chart.backend_coord(p) == first) {
                // A lone point, or points that all fall on one pixel, leave no visible line.
                chart
                    .draw_series(std::iter::once(Circle::new(start, 3, colour.filled())))
                    .map_err(text)?;
            } else if dashed {
                chart
                    .draw_series(DashedLineSeries::new(
                        run.iter().copied(),
                        fonts.px(10.0),
                        fonts.px(6.0),
                        line,
                    ))
                    .map_err(text)?;
            } else {
                chart
                    .draw_series(LineSeries::new(run.iter().copied(), line))
                    .map_err(text)?;
            }
        }
    }

    if points().next().is_none() {
        let (cx, cy) = ((xr.start + xr.end) / 2, (yr.start + yr.end) / 2);
        let (bx, by) = area.get_base_pixel();
        area.draw(&Text::new(
            "no data",
            (cx - bx, cy - by),
            style(fonts.axis, RGBColor(140, 140, 140)).pos(Pos::new(HPos::Center, VPos::Center)),
        ))
        .map_err(text)?;
    }

    if let (Some(legend), Some((x, y))) = (&legend, legend_at) {
        let (bx, by) = area.get_base_pixel();
        legend.draw(&area, (x - bx, y - by), &legend_style)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const PNG_MAGIC: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

    /// Checks the PNG signature and the size in the IHDR chunk; returns the file length.
    fn assert_png(path: &Path, width: u32, height: u32) -> usize {
        let bytes = std::fs::read(path).expect("PNG written");
        assert!(bytes.len() > 24, "{} is too short", path.display());
        assert_eq!(bytes[..8], PNG_MAGIC, "{} is not a PNG", path.display());
        assert_eq!(&bytes[12..16], b"IHDR");
        let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
        assert_eq!((w, h), (width, height));
        bytes.len()
    }

    fn series(label: &str, x: Vec<f64>, y: Vec<f64>) -> Series {
        Series {
            label: label.to_string(),
            x,
            y,
            ..Default::default()
        }
    }

    fn panel(title: &str, series: Vec<Series>, log_x: bool) -> Panel {
        Panel {
            title: title.to_string(),
            x_label: "x [unit]".to_string(),
            y_label: "y [unit]".to_string(),
            series,
            log_x,
        }
    }

    /// Hysteresis loops of a damper (force lagging displacement more with frequency) and the
    /// matching dynamic stiffness over frequency: what a characterisation report shows.
    fn sample_panels() -> Vec<Panel> {
        let frequencies = [0.5, 1.0, 2.0, 5.0, 10.0];
        let loops = frequencies
            .iter()
            .enumerate()
            .map(|(i, &f)| {
                let amplitude = 10.0 - 1.5 * i as f64;
                let force = 2.0 + 1.2 * f64::sqrt(f);
                let lag = 0.15 + 0.12 * i as f64;
                let t: Vec<f64> = (0..=200).map(|k| 2.0 * PI * f64::from(k) / 200.0).collect();
                series(
                    &format!("{f} Hz"),
                    t.iter().map(|t| amplitude * t.sin()).collect(),
                    t.iter().map(|t| force * (t + lag).sin()).collect(),
                )
            })
            .collect();
        let freq: Vec<f64> = (0..=120)
            .map(|k| 10f64.powf(-1.0 + 3.0 * f64::from(k) / 120.0))
            .collect();
        let stiffness = |f: f64, c: f64| 0.4 * f64::hypot(1.0, f / c);
        let response = vec![
            series(
                "measured",
                freq.clone(),
                freq.iter().map(|&f| stiffness(f, 3.0)).collect(),
            ),
            series(
                "model",
                freq.clone(),
                freq.iter().map(|&f| stiffness(f, 3.3) * 0.97).collect(),
            ),
        ];
        vec![
            Panel {
                title: "Hysteresis loops".to_string(),
                x_label: "Displacement [mm]".to_string(),
                y_label: "Force [kN]".to_string(),
                series: loops,
                log_x: false,
            },
            Panel {
                title: "Dynamic stiffness".to_string(),
                x_label: "Frequency [Hz]".to_string(),
                y_label: "|K| [kN/mm]".to_string(),
                series: response,
                log_x: true,
            },
        ]
    }

    #[test]
    fn writes_sample_figure() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sample.png");
        write_png(&path, "Damper D-17", &sample_panels(), 2, 1600, 700).unwrap();
        assert!(assert_png(&path, 1600, 700) > 10_000);
    }

    /// Writes the sample figure to the temp directory for a look by eye:
    /// `cargo test -p hisrig plot::tests::look -- --ignored`.
    #[test]
    #[ignore = "writes a file for visual inspection"]
    fn look_at_sample_figure() {
        let path = std::env::temp_dir().join("plot-sample.png");
        write_png(
            &path,
            "Damper D-17: characterisation",
            &sample_panels(),
            2,
            1600,
            700,
        )
        .unwrap();
        let dir = std::env::temp_dir().join("plot-degenerate.png");
        write_png(
            &dir,
            "Degenerate inputs",
            &degenerate_panels(),
            3,
            1500,
            900,
        )
        .unwrap();
    }

    fn degenerate_panels() -> Vec<Panel> {
        let nan = f64::NAN;
        let inf = f64::INFINITY;
        vec![
            panel("no series", vec![], false),
            panel(
                "empty and all-NaN series",
                vec![
                    series("empty", vec![], vec![]),
                    series("NaN", vec![nan, nan], vec![nan, 1.0]),
                ],
                false,
            ),
            panel(
                "single point",
                vec![series("p", vec![3.0], vec![-2.0])],
                false,
            ),
            panel(
                "zero range",
                vec![series("flat", vec![1.0, 1.0, 1.0], vec![0.0, 0.0, 0.0])],
                false,
            ),
            panel(
                "gaps and infinities",
                vec![
                    series(
                        "a",
                        vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
                        vec![0.0, 1.0, nan, 3.0, inf, 5.0, 4.0],
                    ),
                    // Lengths differ on purpose: surplus x values are ignored.
                    series("b", vec![0.0, 2.0, 4.0, 6.0], vec![5.0, 1.0]),
                ],
                false,
            ),
            panel(
                "log x with non-positive x",
                vec![series(
                    "r",
                    vec![-1.0, 0.0, 2.0, 3.0, 4.0],
                    vec![1.0, 2.0, 3.0, 4.0, 5.0],
                )],
                true,
            ),
            panel(
                "log x, single point",
                vec![series("r", vec![10.0], vec![1.0])],
                true,
            ),
            panel(
                "huge and tiny values",
                vec![
                    series("big", vec![0.0, 1e299, 1e301], vec![-1e299, 1e299, 0.0]),
                    series("small", vec![1e-200, 2e-200], vec![3e-200, 1e-200]),
                ],
                false,
            ),
            panel(
                "twelve series with a very long title that cannot possibly fit into the panel",
                (0..12)
                    .map(|i| {
                        let x: Vec<f64> = (0..50).map(f64::from).collect();
                        let y = x.iter().map(|x| (x / 8.0 + f64::from(i)).sin()).collect();
                        series(&format!("series number {i}"), x, y)
                    })
                    .collect(),
                false,
            ),
        ]
    }

    #[test]
    fn survives_degenerate_inputs() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("degenerate.png");
        write_png(
            &path,
            "Degenerate inputs",
            &degenerate_panels(),
            3,
            1500,
            900,
        )
        .unwrap();
        assert!(assert_png(&path, 1500, 900) > 5_000);
    }

    #[test]
    fn survives_odd_layouts() {
        let dir = tempfile::tempdir().unwrap();
        let cases: [(usize, usize, u32, u32); 5] = [
            (0, 0, 400, 300),  // no panels at all
            (2, 0, 640, 480),  // zero columns
            (3, 10, 900, 300), // more columns than panels
            (9, 3, 60, 40),    // panels far too small for their text
            (1, 1, 1, 1),
        ];
        for (i, (n, columns, w, h)) in cases.into_iter().enumerate() {
            let panels: Vec<Panel> = sample_panels().into_iter().cycle().take(n).collect();
            let path = dir.path().join(format!("layout-{i}.png"));
            write_png(&path, "", &panels, columns, w, h).unwrap();
            assert_png(&path, w, h);
        }
    }

    #[test]
    fn rejects_bad_sizes_and_paths_with_the_path_in_the_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("zero.png");
        let err = write_png(&path, "t", &sample_panels(), 2, 0, 100).unwrap_err();
        assert!(err.to_string().contains("zero.png"), "{err}");
        assert!(!path.exists());
        assert!(write_png(&path, "t", &[], 1, 100_000, 100_000).is_err());

        let jpeg = dir.path().join("plot.jpg");
        assert!(write_png(&jpeg, "t", &sample_panels(), 2, 800, 400).is_err());
        assert!(!jpeg.exists());

        let missing = dir.path().join("no-such-dir").join("plot.png");
        let err = write_png(&missing, "t", &sample_panels(), 2, 800, 400).unwrap_err();
        let PlotError::Draw { path, .. } = &err;
        assert_eq!(path, &missing);
    }

    #[test]
    fn linear_ticks_are_round_numbers() {
        let axis = Axis::from_values([0.0, 1.0].into_iter(), Scale::Linear);
        let (ticks, format) = axis.ticks(6);
        let labels: Vec<String> = ticks.iter().map(|&v| format.format(v)).collect();
        assert_eq!(labels, ["0", "0.2", "0.4", "0.6", "0.8", "1.0"]);

        let axis = Axis::from_values([-3e7, 4e7].into_iter(), Scale::Linear);
        let (ticks, format) = axis.ticks(8);
        assert!(ticks.len() >= 4 && ticks.len() <= 8, "{ticks:?}");
        assert_eq!(format.format(2e7), "2e7");
        assert_eq!(TickFormat::Scientific(1).format(1.5e6), "1.5e6");
        assert_eq!(TickFormat::Scientific(1).format(-2e6), "-2e6");
        assert_eq!(TickFormat::Fixed(1).format(-0.0), "0");
    }

    #[test]
    fn log_ticks_cover_narrow_and_wide_ranges() {
        let wide = Axis::from_values([0.1, 1000.0].into_iter(), Scale::Log10);
        let (ticks, format) = wide.ticks(6);
        let labels: Vec<String> = ticks.iter().map(|&v| format.format(v)).collect();
        assert_eq!(labels, ["0.1", "1", "10", "100", "1000"]);

        // Less than a decade: plotters' own log axis would show no label at all here.
        let narrow = Axis::from_values([3.0, 7.0].into_iter(), Scale::Log10);
        assert!(narrow.ticks(8).0.len() >= 2);
        let very_narrow = Axis::from_values([100.0, 101.0].into_iter(), Scale::Log10);
        assert!(very_narrow.ticks(5).0.len() >= 2);
    }

    #[test]
    fn zero_ranges_are_padded() {
        assert_eq!(padded_range(Some((0.0, 0.0)), (0.0, 1.0)), (-1.0, 1.0));
        let (lo, hi) = padded_range(Some((200.0, 200.0)), (0.0, 1.0));
        assert!(lo < 200.0 && hi > 200.0 && hi - lo <= 20.0 + 1e-9);
        assert_eq!(padded_range(None, (0.0, 1.0)), (0.0, 1.0));
    }

    #[test]
    fn segment_rectangle_intersection() {
        let rect = (0.0, 0.0, 10.0, 10.0);
        assert!(segment_hits_rect((-5.0, 5.0), (15.0, 5.0), rect));
        assert!(segment_hits_rect((5.0, 5.0), (5.0, 5.0), rect));
        assert!(!segment_hits_rect((-5.0, -1.0), (15.0, -1.0), rect));
        assert!(!segment_hits_rect((11.0, 0.0), (20.0, 10.0), rect));
    }
}
