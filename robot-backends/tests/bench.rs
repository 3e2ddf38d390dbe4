//! Prints `mantis_backends::bench::stepping` figures. A benchmark, not a timed test:
//! `cargo test -p mantis-backends --test bench -- --ignored --nocapture`.

#[test]
#[ignore = "benchmark: run explicitly with --ignored --nocapture"]
fn stepping_pr2_kitchen() {
    let b = mantis_backends::bench::stepping("pr2", "kitchen", 5000).unwrap();
    println!("{b}\n{}", serde_json::to_string_pretty(&b).unwrap());
    assert!(b.handle_steps_per_s > 0.0 && b.python_steps_per_s > 0.0);
}

#[test]
#[ignore = "benchmark: run explicitly with --ignored --nocapture"]
fn round_trip_costs() {
    use mantis_backends::*;
    let sim = SimHandle::spawn(SimConfig::default()).unwrap();
    let t = std::time::Instant::now();
    for _ in 0..2000 {
        sim.state().wait().unwrap();
    }
    println!(
        "state(): {:.1} us",
        t.elapsed().as_secs_f64() / 2000.0 * 1e6
    );
    let t = std::time::Instant::now();
    for _ in 0..2000 {
        sim.step(0.0).wait().unwrap();
    }
    println!(
        "step(0): {:.1} us",
        t.elapsed().as_secs_f64() / 2000.0 * 1e6
    );
    let t = std::time::Instant::now();
    for _ in 0..2000 {
        sim.set_gripper("r_arm", 0.01).wait().unwrap();
    }
    println!(
        "set_gripper (no state): {:.1} us",
        t.elapsed().as_secs_f64() / 2000.0 * 1e6
    );
    let t = std::time::Instant::now();
    for _ in 0..2000 {
        sim.step(0.001).wait().unwrap();
    }
    println!(
        "step(0.001): {:.1} us",
        t.elapsed().as_secs_f64() / 2000.0 * 1e6
    );
    let names: Vec<String> = sim
        .description()
        .joints
        .iter()
        .filter(|j| j.group.ends_with("arm"))
        .map(|j| j.name.clone())
        .collect();
    let t = std::time::Instant::now();
    for _ in 0..2000 {
        let _ = sim.set_joint_targets(names.iter().map(|n| (n.clone(), 0.0)).collect());
        sim.step(0.001).wait().unwrap();
    }
    println!(
        "targets + step(0.001): {:.1} us",
        t.elapsed().as_secs_f64() / 2000.0 * 1e6
    );
    let r = sim.python_step_rate(1000).wait().unwrap();
    println!("python mj_step: {:.1} us", 1e6 / r);
    let d = sim.description();
    println!(
        "links {} joints {} geoms {}",
        d.links.len(),
        d.joints.len(),
        d.geoms.len()
    );
    let s = sim.state().wait().unwrap();
    println!("bodies {}", s.world_from_bodies.len());
}
