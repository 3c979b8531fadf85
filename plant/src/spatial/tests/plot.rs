//! Unit tests of `src/spatial/plot.rs`.

use super::*;

#[test]
fn plot_writes_a_png_of_a_shipped_map() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("k.png");
    let map = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/maps/line-20-spans.toml");
    plot_file(&map, &out).unwrap();
    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
}
