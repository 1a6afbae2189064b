//! A hand-eye result as a ROS static transform: the YAML rovis writes (and reads back at
//! start), and the argument line of `static_transform_publisher`. The YAML is the frames and
//! the numbers only, in ROS's order (x y z, then the quaternion's x y z w), so a launch file or
//! a script can take it without rovis.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

/// A transform between two named frames (`parent_T_child`).
#[derive(Debug, Clone, PartialEq)]
pub struct StaticTransform {
    pub parent: String,
    pub child: String,
    pub transform: Isometry3<f64>,
}

impl StaticTransform {
    /// `x y z qx qy qz qw parent child`, as `static_transform_publisher` takes them.
    pub fn arguments(&self) -> String {
        let (t, q) = (
            self.transform.translation.vector,
            self.transform.rotation.quaternion(),
        );
        format!(
            "{:.9} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9} {} {}",
            t.x, t.y, t.z, q.i, q.j, q.k, q.w, self.parent, self.child
        )
    }

    /// The YAML form, `comment` (one line) above it.
    pub fn to_yaml(&self, comment: &str) -> String {
        let (t, q) = (
            self.transform.translation.vector,
            self.transform.rotation.quaternion(),
        );
        format!(
            "# {comment}\n# ros2 run tf2_ros static_transform_publisher {}\n\
             parent_frame: {}\nchild_frame: {}\n\
             translation: {{x: {:.9}, y: {:.9}, z: {:.9}}}\n\
             rotation: {{x: {:.9}, y: {:.9}, z: {:.9}, w: {:.9}}}\n",
            self.arguments(),
            self.parent,
            self.child,
            t.x,
            t.y,
            t.z,
            q.i,
            q.j,
            q.k,
            q.w
        )
    }

    /// Reads the YAML form back (comments and key order free); the quaternion must be of unit
    /// norm within 1e-6.
    pub fn from_yaml(text: &str) -> Result<Self, String> {
        let mut parent = None;
        let mut child = None;
        let mut translation = None;
        let mut rotation = None;
        for line in text.lines() {
            let line = line.split('#').next().unwrap_or_default().trim();
            let Some((key, value)) = line.split_once(':') else {
                continue;
            };
            let value = value.trim();
            match key.trim() {
                "parent_frame" => parent = Some(value.to_owned()),
                "child_frame" => child = Some(value.to_owned()),
                "translation" => translation = Some(flow_map(value, &["x", "y", "z"])?),
                "rotation" => rotation = Some(flow_map(value, &["x", "y", "z", "w"])?),
                _ => {}
            }
        }
        let missing = |what: &str| format!("the static transform has no {what}");
        let t = translation.ok_or_else(|| missing("translation"))?;
        let q = rotation.ok_or_else(|| missing("rotation"))?;
        let quaternion = Quaternion::new(q[3], q[0], q[1], q[2]);
        if (quaternion.norm() - 1.0).abs() > 1e-6 {
            return Err(format!(
                "the rotation has norm {}, not 1",
                quaternion.norm()
            ));
        }
        Ok(StaticTransform {
            parent: parent.ok_or_else(|| missing("parent_frame"))?,
            child: child.ok_or_else(|| missing("child_frame"))?,
            transform: Isometry3::from_parts(
                Translation3::new(t[0], t[1], t[2]),
                UnitQuaternion::from_quaternion(quaternion),
            ),
        })
    }
}

/// `{x: 1, y: 2, z: 3}`: the numbers of `keys`, in that order.
fn flow_map(text: &str, keys: &[&str]) -> Result<Vec<f64>, String> {
    let inner = text
        .strip_prefix('{')
        .and_then(|rest| rest.strip_suffix('}'))
        .ok_or_else(|| format!("'{text}' is not a {{key: value}} map"))?;
    let mut values = vec![None; keys.len()];
    for entry in inner.split(',') {
        let (key, value) = entry
            .split_once(':')
            .ok_or_else(|| format!("'{entry}' is not key: value"))?;
        if let Some(index) = keys.iter().position(|wanted| *wanted == key.trim()) {
            let number: f64 = value
                .trim()
                .parse()
                .map_err(|_| format!("'{}' is not a number", value.trim()))?;
            if !number.is_finite() {
                return Err(format!("{} is not finite", key.trim()));
            }
            values[index] = Some(number);
        }
    }
    keys.iter()
        .zip(values)
        .map(|(key, value)| value.ok_or_else(|| format!("'{text}' has no {key}")))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_yaml_reads_back_to_the_same_transform() {
        let written = StaticTransform {
            parent: "flange".into(),
            child: "line_optical".into(),
            transform: Isometry3::from_parts(
                Translation3::new(0.03, -0.05, 0.12),
                UnitQuaternion::from_euler_angles(0.2, -0.1, 1.2),
            ),
        };
        let text = written.to_yaml("flange_T_line_optical");
        let read = StaticTransform::from_yaml(&text).unwrap();
        assert_eq!(
            (read.parent.as_str(), read.child.as_str()),
            ("flange", "line_optical")
        );
        let difference = written.transform.inverse() * read.transform;
        assert!(difference.translation.vector.norm() < 1e-9);
        assert!(difference.rotation.angle() < 1e-8);
        // Key order and spacing are free; a broken quaternion is refused.
        let reordered = "child_frame: c\nrotation: {w: 1.0, z: 0, y: 0, x: 0}\nparent_frame: p\ntranslation: {z: 3, x: 1, y: 2}\n";
        let read = StaticTransform::from_yaml(reordered).unwrap();
        assert_eq!(read.transform.translation.vector.x, 1.0);
        let broken = reordered.replace("w: 1.0", "w: 2.0");
        assert!(
            StaticTransform::from_yaml(&broken)
                .unwrap_err()
                .contains("norm")
        );
        assert!(
            StaticTransform::from_yaml("parent_frame: p\n")
                .unwrap_err()
                .contains("translation")
        );
    }
}
