//! The car body's floor points where N_MV is evaluated, and the mean over them.
//!
//! The reference asks for 33 locations spread over the floor without giving them.
//! The default layout is 11 stations along the car body by 3 across (left, centre,
//! right). The vehicle model computes each point's floor acceleration from the
//! rigid and flexible car-body motion; this module only places the points and
//! averages the results.

use super::{ComfortError, NmvResult};

/// Number of points of the default layout.
pub const FLOOR_POINTS: usize = 33;

/// Car body length (m), from the vehicle reference.
const CAR_BODY_LENGTH_M: f64 = 25.0;
/// Car body width (m), from the vehicle reference.
const CAR_BODY_WIDTH_M: f64 = 3.26;
/// Distance of the outermost stations from the car-body ends (m): end walls and
/// vestibules, where nobody sits (own choice).
const END_CLEARANCE_M: f64 = 1.5;
/// Lateral offset of the left and right rows from the centre line (m): about the
/// window seats, 0.43 m inside the side walls (own choice).
const SIDE_OFFSET_M: f64 = 1.2;
const _: () = assert!(SIDE_OFFSET_M < CAR_BODY_WIDTH_M / 2.0);
/// Floor height above rail (m): not given in the references; a plausible value
/// for a high-floor high-speed car (own choice).
const FLOOR_HEIGHT_ABOVE_RAIL_M: f64 = 1.25;
/// Car body centre of mass above rail (m): the vehicle reference's proposed
/// default.
const COM_HEIGHT_ABOVE_RAIL_M: f64 = 1.8;

/// A floor location, relative to the car body centre of mass (axes as in the
/// module `comfort`: x forward, y left, z up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorPoint {
    /// Longitudinal position (m), positive towards the leading end.
    pub x_m: f64,
    /// Lateral position (m), positive to the left.
    pub y_m: f64,
    /// Vertical position (m), negative below the centre of mass.
    pub z_m: f64,
}

/// The set of floor points over which N_MV is averaged.
#[derive(Debug, Clone, PartialEq)]
pub struct FloorLayout {
    points: Vec<FloorPoint>,
}

impl FloorLayout {
    /// A layout of the given points; refused if empty or a coordinate is not finite.
    pub fn new(points: Vec<FloorPoint>) -> Result<Self, ComfortError> {
        if points.is_empty() {
            return Err(ComfortError::BadLayout("no points".into()));
        }
        if let Some((i, p)) = points
            .iter()
            .enumerate()
            .find(|(_, p)| !(p.x_m.is_finite() && p.y_m.is_finite() && p.z_m.is_finite()))
        {
            return Err(ComfortError::BadLayout(format!(
                "point {i} at ({}, {}, {}) m: coordinates must be finite",
                p.x_m, p.y_m, p.z_m
            )));
        }
        Ok(FloorLayout { points })
    }

    /// The default 33 points: 11 stations equally spaced from x = -11.0 m to
    /// +11.0 m (2.2 m apart, 1.5 m from the ends of the 25 m car body), each with a
    /// left (y = +1.2 m), centre (y = 0) and right (y = -1.2 m) point, on the floor
    /// at z = -0.55 m (floor 1.25 m above rail, centre of mass 1.8 m). Point
    /// 3 i + j is station i (rear to front) and row j (left, centre, right).
    pub fn standard() -> Self {
        const STATIONS: usize = 11;
        let half_span_m = CAR_BODY_LENGTH_M / 2.0 - END_CLEARANCE_M;
        let pitch_m = 2.0 * half_span_m / (STATIONS - 1) as f64;
        let z_m = FLOOR_HEIGHT_ABOVE_RAIL_M - COM_HEIGHT_ABOVE_RAIL_M;
        let points = (0..STATIONS)
            .flat_map(|i| {
                let x_m = -half_span_m + i as f64 * pitch_m;
                [SIDE_OFFSET_M, 0.0, -SIDE_OFFSET_M].map(|y_m| FloorPoint { x_m, y_m, z_m })
            })
            .collect();
        FloorLayout { points }
    }

    /// The points, in layout order.
    pub fn points(&self) -> &[FloorPoint] {
        &self.points
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Always false: a layout has at least one point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

impl Default for FloorLayout {
    fn default() -> Self {
        FloorLayout::standard()
    }
}

/// The headline comfort figures of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeanComfort {
    /// Arithmetic mean of N_MV over the floor points: the headline index.
    pub nmv_mean: f64,
    /// Largest N_MV of any point.
    pub nmv_max: f64,
    /// Index (layout order) of the point with the largest N_MV.
    pub worst_point: usize,
}

/// Mean (and worst) N_MV over the points of `layout`, from one result per point in
/// layout order.
pub fn mean_comfort(
    layout: &FloorLayout,
    results: &[NmvResult],
) -> Result<MeanComfort, ComfortError> {
    if results.len() != layout.len() {
        return Err(ComfortError::PointCount {
            got: results.len(),
            expected: layout.len(),
        });
    }
    let mut worst_point = 0;
    for (i, r) in results.iter().enumerate() {
        if r.nmv > results[worst_point].nmv {
            worst_point = i;
        }
    }
    Ok(MeanComfort {
        nmv_mean: results.iter().map(|r| r.nmv).sum::<f64>() / results.len() as f64,
        nmv_max: results[worst_point].nmv,
        worst_point,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::comfort::WbSet;

    fn result(nmv: f64) -> NmvResult {
        NmvResult {
            nmv,
            ax95_mps2: 0.0,
            ay95_mps2: 0.0,
            az95_mps2: nmv / 6.0,
            windows: 60,
            wb: WbSet::En,
        }
    }

    #[test]
    fn the_standard_layout_covers_the_floor_symmetrically() {
        let layout = FloorLayout::standard();
        assert_eq!(layout.len(), FLOOR_POINTS);
        let p = layout.points();
        assert_eq!(
            p[0],
            FloorPoint {
                x_m: -11.0,
                y_m: 1.2,
                z_m: -0.55
            }
        );
        assert!((p[32].x_m - 11.0).abs() < 1e-12 && p[32].y_m == -1.2);
        // Centre point of the middle station sits over the centre of mass.
        assert!(p[16].x_m.abs() < 1e-12 && p[16].y_m == 0.0);
        for q in p {
            assert!(q.x_m.abs() <= CAR_BODY_LENGTH_M / 2.0);
            assert!(q.y_m.abs() < CAR_BODY_WIDTH_M / 2.0);
            // Mirror images are in the layout too.
            assert!(p
                .iter()
                .any(|r| (r.x_m + q.x_m).abs() < 1e-9 && (r.y_m + q.y_m).abs() < 1e-9));
        }
    }

    #[test]
    fn the_mean_is_over_all_points() {
        let layout = FloorLayout::standard();
        let results: Vec<NmvResult> = (0..33).map(|i| result(f64::from(i))).collect();
        let m = mean_comfort(&layout, &results).unwrap();
        // 0 + 1 + .. + 32 = 528, over 33.
        assert!((m.nmv_mean - 16.0).abs() < 1e-12);
        assert_eq!((m.nmv_max, m.worst_point), (32.0, 32));
        let err = mean_comfort(&layout, &results[..32]).unwrap_err();
        assert_eq!(
            err.to_string(),
            "32 per-point results for a floor layout of 33 points"
        );
    }

    #[test]
    fn bad_layouts_are_refused() {
        assert!(FloorLayout::new(vec![]).is_err());
        let err = FloorLayout::new(vec![FloorPoint {
            x_m: f64::NAN,
            y_m: 0.0,
            z_m: 0.0,
        }])
        .unwrap_err();
        assert!(err.to_string().contains("point 0"), "{err}");
    }
}
