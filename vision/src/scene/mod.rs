//! The World Model's scene: the recognised objects a planner grasps and avoids, in the robot's
//! base frame, kept across requests.
//!
//! Each view of the cell (a reconstruction whose `base_T_camera` is known) is a set of
//! observations and the region of the image that was searched. [`Scene::observe`] associates
//! each observation with the object it saw again — same class, and its reference point
//! (a bottle's top neck, a handle's middle) inside a χ² gate on both covariances or nearer
//! than two such objects can stand — and fuses it in; what matches nothing is a new object.
//! An object whose reference point was inside the searched region but that nothing matched
//! was not where it was believed to be: it is marked stale, and removed when that happens
//! again ([`MISSES_TO_REMOVE`]). Objects outside the view are left as they are: a head turned
//! away says nothing about them.
//!
//! Occlusion is not modelled: an object hidden behind another from one head pose counts as a
//! miss from it.

mod picture;
mod primitive;

#[cfg(test)]
mod tests;

use nalgebra::{Isometry3, Matrix3, Vector3};
use opencv::core::Rect;

pub use picture::scene_svg;
pub use primitive::{Primitive, Shape, of_reconstructed};

use crate::frames::UncertainTransform;
use crate::stereo::reconstruct::Reconstruction;

use crate::frames::UncertainPoint;
use crate::segment::ObjectClass;
use crate::stereo::camera_model::PinholeIntrinsics;

/// The χ² quantile with three degrees of freedom that 99.9 % of honest differences stay below:
/// the association gate, wide because a missed association duplicates an object.
pub const GATE_CHI_SQUARED: f64 = 16.266;
/// Misses (inside the searched region, not found) after which an object is removed; the first
/// marks it stale.
pub const MISSES_TO_REMOVE: u32 = 2;
/// Pixels inside the searched region's border a reference point must project to for the object
/// to count as expected there (one at the border may have been cut off and not recognised).
const VISIBILITY_MARGIN_PX: f64 = 8.0;

/// One recognised object of one view, in the base frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    pub class: ObjectClass,
    /// The reference point and its covariance (the stereo's, the mount's and the robot's).
    pub position: UncertainPoint,
    pub primitive: Primitive,
}

/// What a view could see: where the camera was and the image region that was searched.
#[derive(Debug, Clone)]
pub struct View {
    pub camera_id: String,
    pub base_t_camera: Isometry3<f64>,
    pub intrinsics: PinholeIntrinsics,
    pub searched: Rect,
    /// Capture time, milliseconds since the Unix epoch.
    pub time_ms: i64,
}

impl View {
    /// Whether a base-frame point projects inside the searched region, in front of the camera.
    pub fn expects(&self, point: &Vector3<f64>) -> bool {
        let in_camera = self
            .base_t_camera
            .inverse_transform_point(&(*point).into())
            .coords;
        let Some(pixel) = self.intrinsics.project(&in_camera) else {
            return false;
        };
        let r = self.searched;
        pixel.x >= f64::from(r.x) + VISIBILITY_MARGIN_PX
            && pixel.y >= f64::from(r.y) + VISIBILITY_MARGIN_PX
            && pixel.x <= f64::from(r.x + r.width) - VISIBILITY_MARGIN_PX
            && pixel.y <= f64::from(r.y + r.height) - VISIBILITY_MARGIN_PX
    }
}

/// An object of the scene.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneObject {
    /// Stable for the object's life: `bottle-3`, never reused.
    pub id: String,
    pub class: ObjectClass,
    /// The fused reference point.
    pub position: UncertainPoint,
    pub primitive: Primitive,
    /// Views that found it.
    pub observations: u32,
    /// Views since it was last found that expected it and did not find it.
    pub misses: u32,
    pub source_camera: String,
    pub first_seen_ms: i64,
    pub last_seen_ms: i64,
}

impl SceneObject {
    /// Not found where it was believed to be, the last time it was looked for.
    pub fn is_stale(&self) -> bool {
        self.misses > 0
    }
}

/// What one call changed, in order: what a watcher applies to its copy.
#[derive(Debug, Clone, PartialEq)]
pub enum Change {
    Added(SceneObject),
    /// Seen again (merged), or marked stale.
    Updated(SceneObject),
    Removed {
        id: String,
        reason: String,
    },
}

/// What [`Scene::observe`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct Observed {
    pub changes: Vec<Change>,
    /// Per observation, the object it is now part of.
    pub ids: Vec<String>,
}

/// The scene: objects by id, and the counter their ids come from.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Scene {
    objects: Vec<SceneObject>,
    next_id: u64,
}

impl Scene {
    /// A scene as stored: its objects and the next id to hand out (ids are never reused, so a
    /// planner holding `bottle-3` cannot meet a different bottle under that name).
    pub fn restored(objects: Vec<SceneObject>, next_id: u64) -> Self {
        Self { objects, next_id }
    }

    pub fn objects(&self) -> &[SceneObject] {
        &self.objects
    }

    pub fn next_id(&self) -> u64 {
        self.next_id
    }

    /// Takes in one view's observations (see the module's description): what changed, and the
    /// id each observation was given or merged into, in their order.
    pub fn observe(&mut self, view: &View, observations: Vec<Observation>) -> Observed {
        let assigned = self.associate(&observations);
        let mut changes = Vec::new();
        let mut ids = Vec::with_capacity(observations.len());
        let mut matched = vec![false; self.objects.len()];
        for (observation, object) in observations.into_iter().zip(assigned) {
            match object {
                Some(index) => {
                    matched[index] = true;
                    let object = &mut self.objects[index];
                    fuse(object, observation, view);
                    ids.push(object.id.clone());
                    changes.push(Change::Updated(object.clone()));
                }
                None => {
                    let object = SceneObject {
                        id: format!("{}-{}", observation.class.name(), self.next_id),
                        class: observation.class,
                        position: observation.position,
                        primitive: observation.primitive,
                        observations: 1,
                        misses: 0,
                        source_camera: view.camera_id.clone(),
                        first_seen_ms: view.time_ms,
                        last_seen_ms: view.time_ms,
                    };
                    self.next_id += 1;
                    ids.push(object.id.clone());
                    changes.push(Change::Added(object.clone()));
                    self.objects.push(object);
                }
            }
        }
        let mut index = 0;
        self.objects.retain_mut(|object| {
            let missed =
                index < matched.len() && !matched[index] && view.expects(&object.position.position);
            index += 1;
            if !missed {
                return true;
            }
            object.misses += 1;
            if object.misses >= MISSES_TO_REMOVE {
                changes.push(Change::Removed {
                    id: object.id.clone(),
                    reason: format!(
                        "not found by {} views that should have seen it, the last from '{}'",
                        object.misses, view.camera_id
                    ),
                });
                false
            } else {
                changes.push(Change::Updated(object.clone()));
                true
            }
        });
        Observed { changes, ids }
    }

    /// Removes the objects seen least recently (the longest unseen first, then the fewest
    /// times seen) until at most `limit` remain: a scene that is never looked at again where
    /// it holds objects would otherwise grow with every new object for as long as rovisd runs.
    pub fn evict_beyond(&mut self, limit: usize) -> Vec<Change> {
        if self.objects.len() <= limit {
            return Vec::new();
        }
        let mut order: Vec<usize> = (0..self.objects.len()).collect();
        order.sort_by_key(|index| {
            let object = &self.objects[*index];
            (object.last_seen_ms, object.observations)
        });
        let evicted: std::collections::BTreeSet<usize> = order[..self.objects.len() - limit]
            .iter()
            .copied()
            .collect();
        let mut index = 0;
        let mut changes = Vec::new();
        self.objects.retain(|object| {
            let keep = !evicted.contains(&index);
            index += 1;
            if !keep {
                changes.push(Change::Removed {
                    id: object.id.clone(),
                    reason: format!(
                        "the scene holds at most {limit} objects and this one was seen least recently"
                    ),
                });
            }
            keep
        });
        changes
    }

    /// Removes one object; `None` when there is none of that id.
    pub fn forget(&mut self, id: &str) -> Option<SceneObject> {
        let index = self.objects.iter().position(|object| object.id == id)?;
        Some(self.objects.remove(index))
    }

    /// Removes every object (ids still count on).
    pub fn clear(&mut self) -> Vec<SceneObject> {
        std::mem::take(&mut self.objects)
    }

    /// For each observation, the object it saw again: the pairs that pass the gate, cheapest
    /// first, each object and observation used once (so two bottles seen side by side stay two
    /// even when both are inside each other's gate).
    fn associate(&self, observations: &[Observation]) -> Vec<Option<usize>> {
        let mut pairs = Vec::new();
        for (o, observation) in observations.iter().enumerate() {
            for (s, object) in self.objects.iter().enumerate() {
                if let Some(cost) = gate(object, observation) {
                    pairs.push((cost, o, s));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut assigned = vec![None; observations.len()];
        let mut taken = vec![false; self.objects.len()];
        for (_, o, s) in pairs {
            if assigned[o].is_none() && !taken[s] {
                assigned[o] = Some(s);
                taken[s] = true;
            }
        }
        assigned
    }
}

/// The association's cost of `observation` as `object` seen again (the squared Mahalanobis
/// distance of their difference), `None` outside the gate: a different class, or both too far
/// apart for their covariances and further than two such objects can stand.
fn gate(object: &SceneObject, observation: &Observation) -> Option<f64> {
    if object.class != observation.class {
        return None;
    }
    let difference = observation.position.position - object.position.position;
    let combined = object.position.covariance + observation.position.covariance;
    let cost = combined
        .try_inverse()
        .map(|inverse| (difference.transpose() * inverse * difference)[(0, 0)])
        .unwrap_or(f64::INFINITY);
    let exclusion = object
        .primitive
        .shape
        .exclusion_radius_m()
        .min(observation.primitive.shape.exclusion_radius_m());
    (cost <= GATE_CHI_SQUARED || difference.norm() < exclusion).then_some(cost)
}

/// `object` seen again: the reference point by inverse-covariance weighting (the information
/// of both), the primitive's size averaged over the views and its pose moved with the point.
///
/// The views' errors are taken as independent. The part of them that comes from the shared
/// calibration is not, so after many views the fused covariance is narrower than that part
/// alone; the gate's exclusion radius is what keeps such an object from being duplicated.
fn fuse(object: &mut SceneObject, observation: Observation, view: &View) {
    let fused = fuse_points(&object.position, &observation.position);
    let n = f64::from(object.observations);
    let shape = match (object.primitive.shape, observation.primitive.shape) {
        (
            Shape::Cylinder { radius_m, height_m },
            Shape::Cylinder {
                radius_m: r,
                height_m: h,
            },
        ) => Shape::Cylinder {
            radius_m: (n * radius_m + r) / (n + 1.0),
            height_m: (n * height_m + h) / (n + 1.0),
        },
        (Shape::Box { size_m }, Shape::Box { size_m: s }) => Shape::Box {
            size_m: (size_m * n + s) / (n + 1.0),
        },
        (_, newest) => newest,
    };
    // The primitive keeps the newest view's placement relative to the reference point.
    let offset = observation.primitive.pose.translation.vector - observation.position.position;
    let mut pose = observation.primitive.pose;
    pose.translation.vector = fused.position + offset;
    object.position = fused;
    object.primitive = Primitive { shape, pose };
    object.observations += 1;
    object.misses = 0;
    object.source_camera = view.camera_id.clone();
    object.last_seen_ms = view.time_ms;
}

/// Two estimates of one point combined by their information. A singular covariance (a point
/// stated exactly) wins outright.
fn fuse_points(a: &UncertainPoint, b: &UncertainPoint) -> UncertainPoint {
    let (Some(ia), Some(ib)) = (a.covariance.try_inverse(), b.covariance.try_inverse()) else {
        return if a.covariance.determinant() <= b.covariance.determinant() {
            *a
        } else {
            *b
        };
    };
    let Some(covariance) = (ia + ib).try_inverse() else {
        return *b;
    };
    let covariance: Matrix3<f64> = crate::frames::symmetric(covariance);
    UncertainPoint {
        position: covariance * (ia * a.position + ib * b.position),
        covariance,
    }
}

/// The observations of one reconstruction whose `base_T_camera` is known, each with the index
/// of its object in `reconstruction.objects`: every object whose feature points place its
/// primitive, in the base frame.
pub fn observations(
    reconstruction: &Reconstruction,
    left: &PinholeIntrinsics,
    base_t_camera: &UncertainTransform,
) -> Vec<(usize, Observation)> {
    reconstruction
        .objects
        .iter()
        .enumerate()
        .filter_map(|(index, object)| {
            let observation = Observation {
                class: object.class,
                position: base_t_camera.point(&object.position_m, &object.covariance),
                primitive: of_reconstructed(object, left, base_t_camera)?,
            };
            Some((index, observation))
        })
        .collect()
}
