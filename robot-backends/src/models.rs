//! The embedded MJCF files and how a robot and a scene are composed into one model.
//! Procedural scenes (`procedural-<seed>…`, see `procedural.rs`) are generated here on
//! demand and then treated like embedded files.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::sync::OnceLock;

use crate::BackendError;
use crate::procedural::{self, Mechanism};

include!(concat!(env!("OUT_DIR"), "/model_files.rs"));

fn file(path: &str) -> Option<&'static str> {
    MODEL_FILES
        .iter()
        .find(|(p, _)| *p == path)
        .map(|(_, c)| *c)
}

pub(crate) fn scene_names() -> &'static [&'static str] {
    static NAMES: OnceLock<Vec<&'static str>> = OnceLock::new();
    NAMES.get_or_init(|| {
        MODEL_FILES
            .iter()
            .filter_map(|(p, _)| p.strip_prefix("scenes/")?.strip_suffix(".xml"))
            .filter(|n| !n.contains('/'))
            .collect()
    })
}

/// A scene's MJCF: embedded, or generated for a procedural name.
pub(crate) fn scene_xml(scene: &str) -> Result<Cow<'static, str>, BackendError> {
    if let Some((seed, variant)) = procedural::parse_scene_name(scene)? {
        return Ok(Cow::Owned(Mechanism::generate(seed, variant).scene_xml()));
    }
    file(&format!("scenes/{scene}.xml"))
        .map(Cow::Borrowed)
        .ok_or_else(|| unknown_scene(scene, scene_names().iter().copied()))
}

/// The valid names are the given files' and the procedural forms, which no list can hold.
fn unknown_scene<'a>(scene: &str, files: impl Iterator<Item = &'a str>) -> BackendError {
    BackendError::UnknownScene {
        name: scene.to_string(),
        valid: files
            .map(str::to_string)
            .chain(procedural::SCENE_FORMS.iter().map(ToString::to_string))
            .collect(),
    }
}

/// Every `name="..."` attribute value, in document order.
fn names_in_xml(xml: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let mut rest = xml;
    while let Some(i) = rest.find("name=\"") {
        // `name=` must be an attribute of its own, not the tail of e.g. `classname=`.
        let ok = i == 0 || rest.as_bytes()[i - 1].is_ascii_whitespace();
        rest = &rest[i + 6..];
        if let Some(j) = rest.find('"')
            && ok
        {
            out.push(&rest[..j]);
        }
    }
    out
}

/// Objects follow the naming convention body `<o>`, joint `<o>_joint`, site `<o>_handle`.
pub(crate) fn objects_in_xml(xml: &str) -> Vec<String> {
    let names = names_in_xml(xml);
    let set: std::collections::HashSet<&str> = names.iter().copied().collect();
    let mut out: Vec<String> = Vec::new();
    for n in &names {
        if set.contains(format!("{n}_joint").as_str())
            && set.contains(format!("{n}_handle").as_str())
            && !out.iter().any(|o| o == n)
        {
            out.push(n.to_string());
        }
    }
    out
}

/// A robot and a scene, composed as one MJCF document plus the files it includes.
#[derive(Clone, Debug)]
pub(crate) struct ComposedModel {
    pub xml: String,
    /// File name as written in an `<include>` → contents.
    pub assets: BTreeMap<String, String>,
}

/// `extra` files (path relative to `models/`) replace or add to the embedded ones.
pub(crate) fn compose(
    robot: &str,
    scene: &str,
    extra: &[(String, String)],
) -> Result<ComposedModel, BackendError> {
    let mut assets: BTreeMap<String, String> = MODEL_FILES
        .iter()
        .map(|(p, c)| (p.to_string(), c.to_string()))
        .collect();
    for (p, c) in extra {
        assets.insert(p.clone(), c.clone());
    }
    let robot_file = format!("robots/{robot}.xml");
    if !assets.contains_key(&robot_file) {
        let mut valid: Vec<String> = crate::robots().iter().map(ToString::to_string).collect();
        for p in assets.keys() {
            if let Some(n) = p
                .strip_prefix("robots/")
                .and_then(|n| n.strip_suffix(".xml"))
                && !valid.iter().any(|v| v == n)
                && !n.contains('/')
            {
                valid.push(n.to_string());
            }
        }
        return Err(BackendError::UnknownRobot {
            name: robot.to_string(),
            valid,
        });
    }
    let scene_file = format!("scenes/{scene}.xml");
    // A procedural name always means the generated scene: the name is the mechanism's
    // identity in trial records, so no file may stand in for it.
    if let Some((seed, variant)) = procedural::parse_scene_name(scene)? {
        assets.insert(
            scene_file.clone(),
            Mechanism::generate(seed, variant).scene_xml(),
        );
    }
    if !assets.contains_key(&scene_file) {
        let files = assets
            .keys()
            .filter_map(|p| p.strip_prefix("scenes/")?.strip_suffix(".xml"))
            .filter(|n| !n.contains('/'));
        return Err(unknown_scene(scene, files));
    }
    let xml = format!(
        "<mujoco model=\"{robot}_{scene}\">\n  <include file=\"{robot_file}\"/>\n  <include file=\"{scene_file}\"/>\n</mujoco>\n"
    );
    Ok(ComposedModel { xml, assets })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn objects_follow_the_naming_convention() {
        let xml = r#"<body name="door"><joint name="door_joint"/><site name="door_handle"/></body>
                     <body name="shelf"/><geom classname="x" name="drawer"/>
                     <joint name="drawer_joint"/><site name="drawer_handle"/>"#;
        assert_eq!(objects_in_xml(xml), vec!["door", "drawer"]);
    }

    #[test]
    fn procedural_scenes_have_one_object_of_the_conventional_name() {
        for seed in 0..64 {
            for v in ["", "-locked", "-rigid"] {
                let xml = scene_xml(&format!("procedural-{seed}{v}")).unwrap();
                assert_eq!(objects_in_xml(&xml), [procedural::OBJECT], "{seed}{v}");
            }
        }
    }

    #[test]
    fn unknown_scenes_name_the_procedural_forms() {
        let e = scene_xml("moon").unwrap_err();
        assert!(e.to_string().contains("procedural-<seed>"), "{e}");
        let e = compose("pr2", "moon", &[]).unwrap_err();
        assert!(
            matches!(&e, BackendError::UnknownScene { valid, .. }
                if valid.iter().any(|v| v == "kitchen") && valid.iter().any(|v| v == "procedural-<seed>-rigid")),
            "{e}"
        );
        let composed = compose("pr2", "procedural-3-locked", &[]).unwrap();
        assert!(composed.xml.contains("scenes/procedural-3-locked.xml"));
        assert!(composed.assets["scenes/procedural-3-locked.xml"].contains("mechanism_lock"));
        assert!(matches!(
            compose("pr2", "procedural-3-open", &[]),
            Err(BackendError::InvalidArgument { .. })
        ));
    }
}
