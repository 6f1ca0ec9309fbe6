//! Composes the MJCF of a robot: the bare model file plus what the robot config declares.
//!
//! The composition edits the XML text, element by element, by exact `name` attribute, so the result
//! is an ordinary MJCF a user can save, read and load in any MuJoCo (`understudy robot mjcf`).

use std::fmt::Write as _;
use std::path::Path;

use crate::RobotConfig;

/// A failed edit, as text; the caller wraps it with the robot's name.
pub type EditError = String;

/// Returns the composed MJCF. `asset_dir` must be absolute so meshes resolve wherever it is loaded.
pub fn compose(config: &RobotConfig, bare_mjcf: &str, asset_dir: &Path) -> Result<String, EditError> {
    let mut xml = bare_mjcf.to_owned();
    if xml.contains("<actuator") {
        return Err("the MJCF already declares actuators; the robot config declares them instead \
                    (use a bare model such as mjlab's g1.xml)"
            .into());
    }
    absolutize_meshdir(&mut xml, asset_dir)?;

    for joint in &config.joints {
        let motor = config
            .motor(&joint.motor)
            .ok_or_else(|| format!("joint `{}` names unknown motor group `{}`", joint.name, joint.motor))?;
        set_attribute(&mut xml, "joint", &joint.name, "armature", &fmt_num(motor.armature_kg_m2))?;
    }
    let friction = format!("{} 0.005 0.0001", fmt_num(config.floor.friction));
    for geom in &config.floor.foot_geoms {
        set_attribute(&mut xml, "geom", geom, "friction", &friction)?;
        set_attribute(&mut xml, "geom", geom, "condim", &config.floor.foot_condim.to_string())?;
    }

    let sim = &config.sim;
    let option = format!(
        r#"<option timestep="{}" integrator="{}" solver="{}" iterations="{}" ls_iterations="{}"/>"#,
        fmt_num(sim.timestep_secs),
        sim.integrator,
        sim.solver,
        sim.iterations,
        sim.ls_iterations
    );
    remove_self_closing(&mut xml, "option");
    insert_after_open(&mut xml, "mujoco", &format!("\n  {option}"))?;

    let floor = format!(
        "\n    <light name=\"understudy_light\" pos=\"0 0 3\" dir=\"0 0 -1\" directional=\"true\"/>\
         \n    <geom name=\"floor\" type=\"plane\" size=\"0 0 0.05\" friction=\"{friction}\" \
         contype=\"1\" conaffinity=\"1\" rgba=\"0.8 0.8 0.8 1\"/>\n  "
    );
    insert_before_last(&mut xml, "</worldbody>", &floor)?;

    let mut tail = String::from("\n  <actuator>\n");
    for joint in &config.joints {
        let motor = config.motor(&joint.motor).ok_or("motor group vanished")?;
        let a = &config.actuation;
        let _ = writeln!(
            tail,
            r#"    <position name="{name}" joint="{name}" kp="{kp}" kv="{kv}" forcerange="{lo} {hi}" forcelimited="true"/>"#,
            name = joint.name,
            kp = fmt_num(a.stiffness(motor)),
            kv = fmt_num(a.damping(motor)),
            lo = fmt_num(-motor.effort_limit_nm),
            hi = fmt_num(motor.effort_limit_nm),
        );
    }
    tail.push_str("  </actuator>\n  <keyframe>\n");
    let root = &config.default_root;
    let qpos: Vec<String> = root
        .pos_m
        .iter()
        .chain(root.quat_wxyz.iter())
        .chain(config.joints.iter().map(|j| &j.default_rad))
        .map(|x| fmt_num(*x))
        .collect();
    let ctrl: Vec<String> = config.joints.iter().map(|j| fmt_num(j.default_rad)).collect();
    let _ = writeln!(tail, r#"    <key name="default" qpos="{}" ctrl="{}"/>"#, qpos.join(" "), ctrl.join(" "));
    tail.push_str("  </keyframe>\n");
    insert_before_last(&mut xml, "</mujoco>", &tail)?;
    Ok(xml)
}

/// The composed MJCF without the geoms of `visual_class` and the meshes only they used: the same
/// bodies, inertias, collision geometry and actuators, for simulation without rendering. (The G1's
/// visual meshes are 70 MB of model buffer; a batch of simulated robots each holding a copy would not
/// fit in memory.)
pub fn strip_visuals(composed: &str, visual_class: &str) -> String {
    let class = format!("class=\"{visual_class}\"");
    let mut kept = String::with_capacity(composed.len());
    let mut rest = composed;
    while let Some(start) = rest.find("<geom") {
        kept.push_str(&rest[..start]);
        let Some(len) = rest[start..].find('>') else { break };
        let tag = &rest[start..start + len + 1];
        if !(tag.ends_with("/>") && tag.contains(&class)) {
            kept.push_str(tag);
        }
        rest = &rest[start + len + 1..];
    }
    kept.push_str(rest);

    let used: Vec<String> = kept
        .match_indices("<geom")
        .filter_map(|(i, _)| {
            let tag = &kept[i..i + kept[i..].find('>')? + 1];
            attribute_value(tag, "mesh").map(str::to_owned)
        })
        .collect();
    let mut out = String::with_capacity(kept.len());
    let mut rest = kept.as_str();
    while let Some(start) = rest.find("<mesh ") {
        out.push_str(&rest[..start]);
        let Some(len) = rest[start..].find("/>") else { break };
        let tag = &rest[start..start + len + 2];
        if attribute_value(tag, "name").is_some_and(|name| used.iter().any(|u| u == name)) {
            out.push_str(tag);
        }
        rest = &rest[start + len + 2..];
    }
    out.push_str(rest);
    out
}

/// Shortest text that parses back to the same `f64`.
fn fmt_num(x: f64) -> String {
    format!("{x:?}")
}

fn absolutize_meshdir(xml: &mut String, asset_dir: &Path) -> Result<(), EditError> {
    let Some(start) = xml.find("<compiler") else {
        let compiler = format!("\n  <compiler meshdir=\"{}\"/>", asset_dir.display());
        return insert_after_open(xml, "mujoco", &compiler);
    };
    let end = tag_end(xml, start)?;
    let tag = &xml[start..end];
    let meshdir = attribute_value(tag, "meshdir").unwrap_or("");
    let absolute = if Path::new(meshdir).is_absolute() {
        meshdir.to_owned()
    } else {
        asset_dir.join(meshdir).display().to_string()
    };
    let mut tag = tag.to_owned();
    set_attribute_in_tag(&mut tag, "meshdir", &absolute);
    xml.replace_range(start..end, &tag);
    Ok(())
}

/// Sets `attr="value"` on the one `<element name="name" …>` of the document.
fn set_attribute(xml: &mut String, element: &str, name: &str, attr: &str, value: &str) -> Result<(), EditError> {
    let needle = format!("<{element} name=\"{name}\"");
    let mut matches = xml.match_indices(&needle).map(|(i, _)| i).filter(|&i| {
        // The name must end there: `left_foot1` must not match `left_foot10`.
        matches!(xml.as_bytes().get(i + needle.len()), Some(b' ' | b'/' | b'>' | b'\n' | b'\t' | b'\r'))
    });
    let start = matches.next().ok_or_else(|| format!("no <{element} name=\"{name}\"> in the MJCF"))?;
    if matches.next().is_some() {
        return Err(format!("<{element} name=\"{name}\"> appears more than once in the MJCF"));
    }
    let end = tag_end(xml, start)?;
    let mut tag = xml[start..end].to_owned();
    set_attribute_in_tag(&mut tag, attr, value);
    xml.replace_range(start..end, &tag);
    Ok(())
}

/// Index just past the `>` that closes the tag opening at `start`.
fn tag_end(xml: &str, start: usize) -> Result<usize, EditError> {
    xml[start..].find('>').map(|i| start + i + 1).ok_or_else(|| "unterminated tag in the MJCF".into())
}

fn attribute_value<'a>(tag: &'a str, attr: &str) -> Option<&'a str> {
    let key = format!(" {attr}=\"");
    let at = tag.find(&key)? + key.len();
    let len = tag[at..].find('"')?;
    Some(&tag[at..at + len])
}

fn set_attribute_in_tag(tag: &mut String, attr: &str, value: &str) {
    let key = format!(" {attr}=\"");
    if let Some(at) = tag.find(&key) {
        let value_start = at + key.len();
        if let Some(len) = tag[value_start..].find('"') {
            tag.replace_range(value_start..value_start + len, value);
            return;
        }
    }
    let close = if tag.ends_with("/>") { tag.len() - 2 } else { tag.len() - 1 };
    tag.insert_str(close, &format!(" {attr}=\"{value}\""));
}

fn remove_self_closing(xml: &mut String, element: &str) {
    while let Some(start) = xml.find(&format!("<{element} ")).or_else(|| xml.find(&format!("<{element}/"))) {
        match xml[start..].find("/>") {
            Some(len) => xml.replace_range(start..start + len + 2, ""),
            None => return,
        }
    }
}

fn insert_after_open(xml: &mut String, element: &str, text: &str) -> Result<(), EditError> {
    let start = xml.find(&format!("<{element}")).ok_or_else(|| format!("no <{element}> in the MJCF"))?;
    let end = tag_end(xml, start)?;
    xml.insert_str(end, text);
    Ok(())
}

fn insert_before_last(xml: &mut String, marker: &str, text: &str) -> Result<(), EditError> {
    let at = xml.rfind(marker).ok_or_else(|| format!("no {marker} in the MJCF"))?;
    xml.insert_str(at, text);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sets_and_replaces_attributes_by_exact_name() {
        let mut xml = r#"<a><geom name="foot1" size="1"/><geom name="foot10" friction="1"/></a>"#.to_owned();
        set_attribute(&mut xml, "geom", "foot1", "friction", "0.6").unwrap();
        set_attribute(&mut xml, "geom", "foot10", "friction", "0.7").unwrap();
        assert_eq!(xml, r#"<a><geom name="foot1" size="1" friction="0.6"/><geom name="foot10" friction="0.7"/></a>"#);
        assert!(set_attribute(&mut xml, "geom", "foot2", "friction", "1").is_err());
    }

    #[test]
    fn numbers_round_trip() {
        for x in [0.003610_f64, 14.251_926_345_6, -88.0, 0.76] {
            assert_eq!(fmt_num(x).parse::<f64>().unwrap(), x);
        }
    }
}
