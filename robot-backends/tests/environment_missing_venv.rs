//! Without a venv the backend says, in one line, which command repairs it. (Own test binary:
//! the interpreter starts once per process.)

use mantis_backends::*;

#[test]
fn a_missing_venv_names_the_repair_command() {
    // SAFETY: the only test of this binary; nothing else reads the environment meanwhile.
    unsafe { std::env::set_var("MANTIS_VENV", "/nonexistent/mantis-venv") };
    let e = SimHandle::spawn(SimConfig::default()).unwrap_err();
    match &e {
        BackendError::PythonEnvironment { detail, fix } => {
            assert_eq!(fix, "scripts/dev setup");
            assert!(detail.contains("/nonexistent/mantis-venv"), "{detail}");
        }
        other => panic!("{other:?}"),
    }
    let msg = e.to_string();
    assert!(
        !msg.contains('\n') && msg.contains("run `scripts/dev setup`"),
        "{msg}"
    );
    // Asking again gives the same answer, not a crash.
    assert_eq!(SimHandle::spawn(SimConfig::default()).unwrap_err(), e);
}
