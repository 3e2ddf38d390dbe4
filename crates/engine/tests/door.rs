//! The door session on the real simulator: Cody hooks the kitchen drawer and pulls it open,
//! swings the left cabinet door open, follows the dishwasher door down with its torso,
//! by equilibrium point control along the model it learns; the live model answers in the
//! `fit` JSON shape, the trajectory and the model go to the store on disk, and the next
//! session learns its priors from them; bad door options are refused by name; a locked and a
//! rigid generated mechanism end as immovable, under the force limit, their trajectories kept.

use std::sync::Arc;

use mantis_engine::{
    Action, DoorFailure, DoorOptions, DoorReport, Engine, EngineConfig, EngineError, ObjectModel,
    Outcome, Records, SessionInfo, SessionKind, SessionReport, SessionSpec, SessionStatus,
};
use mantis_telemetry::{MemoryTelemetry, TelemetryEvent};

async fn start(engine: &Engine, spec: SessionSpec) -> SessionInfo {
    let Outcome::Session(info) = engine.execute(Action::StartSession(spec)).await.unwrap() else {
        panic!("not a session")
    };
    info
}

fn drawer(door: DoorOptions) -> SessionSpec {
    SessionSpec {
        object: Some("drawer".into()),
        door: Some(door),
        ..SessionSpec::new(SessionKind::Door, "cody", "kitchen")
    }
}

async fn report(engine: &Engine, id: &str) -> DoorReport {
    let info = engine.wait_finished(id).await.unwrap();
    assert_eq!(info.status, SessionStatus::Completed, "{:?}", info.message);
    match info.result {
        Some(SessionReport::Door(r)) => r,
        other => panic!("not a door report: {other:?}"),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cody_pulls_the_drawer_open_learns_it_and_the_next_opening_has_priors() {
    let dir = tempfile::tempdir().unwrap();
    let telemetry = Arc::new(MemoryTelemetry::new());
    let engine = Engine::new(EngineConfig {
        records: Some(Records::open(dir.path()).unwrap()),
        telemetry: telemetry.clone(),
        ..EngineConfig::default()
    });
    let info = start(&engine, drawer(DoorOptions::default())).await;
    let r = report(&engine, &info.id).await;
    assert_eq!((r.robot.as_str(), r.scene.as_str()), ("cody", "kitchen"));
    assert_eq!(r.prior_tracks, 0, "an empty store has no earlier openings");
    let [t] = r.trials.as_slice() else {
        panic!("one trial expected: {r:?}")
    };
    // The thesis's criterion for a drawer: pulled out beyond 0.3 m (its range is 0.4 m).
    assert!(t.success && t.opened > 0.3, "{t:?}");
    assert_eq!(t.opened_unit, "m");
    assert!(t.failure.is_none(), "{t:?}");
    assert_eq!(t.model.as_deref(), Some("prismatic"), "{t:?}");
    assert!(t.axis_error_deg.unwrap() < 6.0, "{t:?}");
    assert!(t.model_error_m.unwrap() < 0.01, "{t:?}");
    assert!(t.radius_error_m.is_none());
    assert!(t.samples >= 20 && t.periods >= 20, "{t:?}");
    assert!(r.success_rate == 1.0);
    let json = serde_json::to_value(SessionReport::Door(r.clone())).unwrap();
    assert_eq!(json["kind"], "door");
    assert_eq!(json["trials"][0]["failure"], serde_json::Value::Null);

    // The live model, in the fit JSON shape.
    let Outcome::Models(models) = engine
        .execute(Action::GetModels {
            session: info.id.clone(),
        })
        .await
        .unwrap()
    else {
        panic!("not models")
    };
    let [ObjectModel::Articulation(m)] = models.objects.as_slice() else {
        panic!("one articulation model expected: {models:?}")
    };
    assert_eq!((m.object.as_str(), m.phase.as_str()), ("drawer", "done"));
    let fit = m.fit.as_ref().expect("a fit");
    assert_eq!(fit["selected"], "prismatic");
    assert!(fit["candidates"].as_array().unwrap().len() >= 2, "{fit}");
    // In the world: the drawer's axis runs along −x.
    let axis = fit["params"]["axis_dir"].as_array().unwrap();
    assert!(axis[0].as_f64().unwrap().abs() > 0.99, "{fit}");

    // What Rerun was sent: the trajectory, the model and the BICs under the contract roots.
    let events = telemetry.events();
    let has = |path: &str| events.iter().any(|e| e.entity().starts_with(path));
    let root = format!("models/{}/door/drawer/", info.id);
    assert!(has(&format!("{root}trajectory")) && has(&format!("{root}model")));
    assert!(has(&format!(
        "metrics/{}/door/drawer/bic/prismatic",
        info.id
    )));
    assert!(events.iter().any(
        |e| matches!(e, TelemetryEvent::LineStrip { entity, .. } if entity.ends_with("/prediction"))
    ));

    // The viewer is asked for the door layout: the 3D view without the floor, three plots.
    let layouts = telemetry.layouts();
    let layout = layouts.last().expect("a layout");
    assert_eq!(layout.views.len(), 4, "{layout:?}");
    assert!(
        layout.views[0]
            .contents
            .iter()
            .any(|c| c.contains("floor") && c.starts_with('-'))
    );
    assert!(
        layout.views[2].contents[0].ends_with("/door/drawer/bic/**"),
        "{layout:?}"
    );
    // The store has the opening; the next session learns its priors from it.
    let second = start(&engine, drawer(DoorOptions::default())).await;
    let r2 = report(&engine, &second.id).await;
    assert_eq!(r2.prior_tracks, 1, "{r2:?}");
    assert!(r2.trials[0].success, "{r2:?}");
    // Without priors the store is not read.
    let third = start(
        &engine,
        drawer(DoorOptions {
            priors: false,
            ..DoorOptions::default()
        }),
    )
    .await;
    assert_eq!(report(&engine, &third.id).await.prior_tracks, 0);
}

/// Cody opening one kitchen object with the default door options.
fn cody_opens(object: &str, seed: u64) -> SessionSpec {
    SessionSpec {
        object: Some(object.into()),
        door: Some(DoorOptions::default()),
        seed,
        ..SessionSpec::new(SessionKind::Door, "cody", "kitchen")
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cody_swings_the_left_cabinet_door_open_and_learns_its_hinge() {
    let engine = Engine::new(EngineConfig::default());
    let info = start(&engine, cody_opens("cabinet_door_left", 0)).await;
    let r = report(&engine, &info.id).await;
    let t = &r.trials[0];
    // The thesis's criterion for a door: beyond 60°.
    assert!(t.success && t.opened > 60f64.to_radians(), "{t:?}");
    assert_eq!(t.opened_unit, "rad");
    assert_eq!(t.model.as_deref(), Some("revolute"), "{t:?}");
    assert!(t.radius_error_m.unwrap() < 0.03, "{t:?}");
    assert!(t.axis_error_deg.unwrap() < 10.0, "{t:?}");
    assert_eq!(t.success_hinge_0_3_rad, Some(true));
}

/// The dishwasher door's handle goes down to 0.3 m at 60°, out of the arm's reach from
/// shoulders at 1.0 m: Cody lowers its torso lift to follow it, and its hook turns with the
/// learned hinge about the lying bar so the lip stays between bar and panel. On an empty
/// store (no prior says hinge): seed 0 read the first 40° of this arc as a slide at σ 2 cm,
/// was pulled into the hinge and stopped at the force limit.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cody_follows_the_dishwasher_door_down_with_its_torso_lift() {
    let engine = Engine::new(EngineConfig::default());
    let info = start(&engine, cody_opens("dishwasher_door", 0)).await;
    let r = report(&engine, &info.id).await;
    assert_eq!(r.prior_tracks, 0);
    let t = &r.trials[0];
    assert!(t.success && t.opened > 60f64.to_radians(), "{t:?}");
    assert_eq!(t.model.as_deref(), Some("revolute"), "{t:?}");
    assert!(!t.used_prior, "{t:?}");
    assert!(t.radius_error_m.unwrap() < 0.015, "{t:?}");
}

/// Seed 4's first ways onto the sliding door's bar leave the hook off it (the handle seen
/// 4 cm from the cradle): the robot backs out and tries the next way in rather than pulling
/// an empty hook; and the ways whose sideways slide under the bar would drag the door open
/// come last, so what opens the door is the pulling (the base sliding along with it).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cody_hooks_the_sliding_door_again_when_it_sees_the_hook_off_the_bar() {
    let engine = Engine::new(EngineConfig::default());
    let info = start(&engine, cody_opens("sliding_door", 4)).await;
    let r = report(&engine, &info.id).await;
    let t = &r.trials[0];
    assert!(t.attempts > 1, "{t:?}");
    assert!(t.success && t.opened > 0.45, "{t:?}");
    assert_eq!(t.model.as_deref(), Some("prismatic"), "{t:?}");
    // The track is the pulling's: at least 40 cm of it at a centimetre per period.
    assert!(t.samples >= 40, "{t:?}");
}

#[tokio::test]
async fn bad_door_options_are_refused_by_name_before_anything_runs() {
    let engine = Engine::new(EngineConfig::default());
    let err = engine
        .execute(Action::StartSession(drawer(DoorOptions {
            stiffness: 0.0,
            ..DoorOptions::default()
        })))
        .await
        .unwrap_err();
    assert!(
        err.is_bad_input() && err.to_string().contains("door.stiffness"),
        "{err}"
    );
    let err = engine
        .execute(Action::StartSession(SessionSpec {
            door: Some(DoorOptions::default()),
            ..SessionSpec::new(SessionKind::Reach, "cody", "kitchen")
        }))
        .await
        .unwrap_err();
    assert!(
        matches!(&err, EngineError::InvalidArgument { field, .. } if field == "door"),
        "{err}"
    );
    // Failure names are the contract's.
    assert_eq!(DoorFailure::HookMissed.as_str(), "hook_missed");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn locked_and_rigid_mechanisms_end_immovable_under_the_force_limit_and_are_kept() {
    let dir = tempfile::tempdir().unwrap();
    let engine = Engine::new(EngineConfig {
        records: Some(Records::open(dir.path()).unwrap()),
        ..EngineConfig::default()
    });
    for (k, scene) in ["procedural-3-locked", "procedural-4-rigid"]
        .iter()
        .enumerate()
    {
        let spec = SessionSpec {
            door: Some(DoorOptions::default()),
            ..SessionSpec::new(SessionKind::Door, "cody", scene)
        };
        let info = start(&engine, spec).await;
        let r = report(&engine, &info.id).await;
        let [t] = r.trials.as_slice() else {
            panic!("one trial expected: {r:?}")
        };
        assert!(!t.success, "{t:?}");
        // The hook was on the handle and pulled; the mechanism gave nothing.
        assert_eq!(t.failure, Some(DoorFailure::Immovable), "{t:?}");
        assert!(t.opened.abs() < 0.01, "{t:?}");
        assert!(t.peak_force_n < 60.0, "{t:?}");
        // The trial names the mechanism it met.
        let m = t
            .mechanism
            .as_ref()
            .expect("a procedural trial names its mechanism");
        assert_eq!(m["scene"], *scene);
        assert_eq!(m["variant"], scene.rsplit('-').next().unwrap());
        // The trajectory is kept: the next session learns from every earlier one.
        assert_eq!(r.prior_tracks, k, "{r:?}");
    }
}
