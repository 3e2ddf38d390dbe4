//! A venv without `mujoco` (here: an empty one made for the test) is reported as a broken
//! environment with the repair command, not as a Python traceback. (Own test binary: the
//! interpreter starts once per process.)

use mantis_backends::*;

#[test]
fn a_venv_without_mujoco_names_the_repair_command() {
    // The venv the backend itself would use: `MANTIS_VENV`, else the one baked in at build time.
    let real = std::env::var_os("MANTIS_VENV").map_or_else(
        || env!("MANTIS_VENV_DEFAULT").into(),
        std::path::PathBuf::from,
    );
    let cfg = std::fs::read_to_string(real.join("pyvenv.cfg")).expect("the project venv exists");
    let home = cfg
        .lines()
        .find_map(|l| l.strip_prefix("home = "))
        .expect("pyvenv.cfg names its base Python")
        .trim()
        .to_string();
    let fake = std::env::temp_dir().join(format!("mantis-empty-venv-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&fake);
    std::fs::create_dir_all(fake.join("bin")).unwrap();
    std::fs::create_dir_all(fake.join("lib/python3/site-packages")).unwrap();
    let base_python = std::fs::canonicalize(real.join("bin/python")).unwrap();
    std::os::unix::fs::symlink(&base_python, fake.join("bin/python")).unwrap();
    std::fs::write(
        fake.join("pyvenv.cfg"),
        format!("home = {home}\ninclude-system-site-packages = false\n"),
    )
    .unwrap();
    // SAFETY: the only test of this binary; nothing else reads the environment meanwhile.
    unsafe { std::env::set_var("MANTIS_VENV", &fake) };
    let e = SimHandle::spawn(SimConfig::default()).unwrap_err();
    let _ = std::fs::remove_dir_all(&fake);
    match &e {
        BackendError::PythonEnvironment { detail, fix } => {
            assert_eq!(fix, "scripts/dev setup");
            assert!(detail.contains("cannot import"), "{detail}");
        }
        other => panic!("{other:?}"),
    }
    assert!(!e.to_string().contains('\n'));
}
