//! The book's generated reference pages (`docs/src/reference/generated/`) are
//! what the code makes now: the rig config's keys, the recorded topics, the exit
//! statuses. Run with `HISRIG_BLESS=1` to rewrite them after a change.

use std::path::PathBuf;

fn generated_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../docs/src/reference/generated")
}

#[test]
fn the_generated_reference_pages_are_up_to_date() {
    let dir = generated_dir();
    let bless = std::env::var_os("HISRIG_BLESS").is_some();
    let mut stale = Vec::new();
    for (name, text) in hisrig::reference::pages() {
        let path = dir.join(name);
        if bless {
            std::fs::create_dir_all(&dir).unwrap();
            std::fs::write(&path, &text).unwrap();
            continue;
        }
        match std::fs::read_to_string(&path) {
            Ok(on_disk) if on_disk == text => {}
            _ => stale.push(name),
        }
    }
    assert!(
        stale.is_empty(),
        "{stale:?} in {} differ from the code: run `HISRIG_BLESS=1 cargo test -p hisrig --test reference_pages` and commit them",
        dir.display()
    );
}

#[test]
fn the_example_config_lists_every_key() {
    assert_eq!(hisrig::reference::undocumented_keys(), Vec::<String>::new());
}

#[test]
fn every_exit_status_is_in_the_page() {
    let page = hisrig::reference::exit_codes_md();
    for e in hisrig::exit::ExitStatus::ALL {
        assert!(page.contains(&format!("| {} | {} |", e.code(), e.meaning())));
    }
}
