//! Dropping models and data frees them: repeated create/drop does not grow the process.
//! (Own test binary, so no other test allocates meanwhile.)

use mujoco::{Data, Model};

const SCENE: &str = r#"
<mujoco>
  <worldbody>
    <geom type="plane" size="1 1 0.1"/>
    <body pos="0 0 0.5"><freejoint/><geom type="box" size="0.1 0.1 0.1"/></body>
  </worldbody>
</mujoco>
"#;

/// Resident set size in bytes (Linux).
fn rss_bytes() -> usize {
    let statm = std::fs::read_to_string("/proc/self/statm").unwrap();
    let pages: usize = statm.split_whitespace().nth(1).unwrap().parse().unwrap();
    pages * 4096
}

fn cycle() {
    let m = Model::from_xml_str(SCENE).unwrap();
    let mut d = Data::new(&m);
    d.step();
    // Touch the data so its pages are resident while it lives.
    assert!(d.qpos()[2] < 0.5);
}

#[test]
fn thousand_models_and_data_do_not_grow_memory() {
    for _ in 0..100 {
        cycle();
    }
    let before = rss_bytes();
    for _ in 0..1000 {
        cycle();
    }
    let after = rss_bytes();
    let growth = after.saturating_sub(before);
    println!("rss before {before} after {after} growth {growth} bytes");
    // One leaked model + data is tens of kB at least (mjData's arena alone is larger), so
    // 1000 leaks would be tens of MB.
    assert!(growth < 4 << 20, "grew by {growth} bytes");
}
