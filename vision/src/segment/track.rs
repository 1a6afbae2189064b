//! The closed loop over time: each object found in a camera stream keeps an id and an interval
//! that follows its hue as the illumination drifts.
//!
//! Per frame, each track's interval is warm-started from the last frame's optimum and moved by
//! a local search on I ([`descend`]); the object is the component of the new interval that
//! overlaps the track's last box. When a track loses its lock (its interval holds no object,
//! or no component overlaps), on the first frame, and every `resweep_every` frames (so that new
//! objects are picked up), the full sweep runs and its objects are matched to the tracks that
//! were not found, by box overlap (not by hue: a sudden change of light moves the hue); whatever
//! stays unmatched gets a new id.
//!
//! In candle light the tracker finds what a single [`super::segment`] finds: where a dim ROI's
//! full sweep gives nothing, it sweeps again as the dim-light attempt does ([`DimLight`]), and
//! once that holds objects it follows them on the ROI's mean at the lower floor until the ROI
//! is no longer dim.

use opencv::core::{Mat, Rect};

use super::pipeline::{
    dim_light_due, dim_light_params, measure, overlap, refinement_limit, segment_measured,
};
use super::{
    Candidate, DescentLimits, DimLight, SegmentParams, ThresholdMode, descend, hue_distance,
    interval_components, interval_object,
};
use crate::{Cancel, VisionError};

#[derive(Debug, Clone, PartialEq)]
pub struct TrackerParams {
    /// The segmentation of the full sweeps (closed loop; an open-loop mode is refused).
    pub segment: SegmentParams,
    /// Frames a track may go unseen before its id is retired.
    pub max_misses: u32,
    /// Full sweep every this many frames even when every track holds (0: only when needed).
    pub resweep_every: u32,
    /// Moves the local search may make per frame.
    pub max_iterations: u32,
}

impl Default for TrackerParams {
    fn default() -> Self {
        Self {
            segment: SegmentParams::default(),
            max_misses: 5,
            resweep_every: 30,
            max_iterations: 30,
        }
    }
}

/// One object in one frame.
#[derive(Debug, Clone)]
pub struct TrackedCandidate {
    /// Stable across frames while the object stays in view.
    pub id: u32,
    pub candidate: Candidate,
    /// Local-search moves this frame (0 for an object acquired by a full sweep).
    pub iterations: u32,
    /// True when the warm-started local search held the object; false when this frame's full
    /// sweep (re)acquired it.
    pub locked: bool,
}

/// What one frame gave.
#[derive(Debug, Clone)]
pub struct TrackStep {
    pub objects: Vec<TrackedCandidate>,
    /// Whether this frame ran the full sweep.
    pub full_sweep: bool,
    /// Ids retired this frame (unseen for more than `max_misses` frames).
    pub retired: Vec<u32>,
    /// The objects were followed as the dim-light attempt segments: on the ROI's mean, at
    /// `segment.chroma.s_min`.
    pub dim_light: bool,
    /// What this frame was segmented with.
    pub segment: SegmentParams,
}

#[derive(Debug, Clone)]
struct Track {
    id: u32,
    start: u8,
    width: u8,
    bbox: Rect,
    misses: u32,
}

/// Tracker state for one ROI of one stream.
#[derive(Debug, Clone)]
pub struct Tracker {
    roi: Rect,
    params: TrackerParams,
    tracks: Vec<Track>,
    next_id: u32,
    frames: u64,
    /// The dim-light attempt that holds the objects, while the ROI stays dim.
    dim_light: Option<DimLight>,
}

impl Tracker {
    /// A tracker for `roi`; the segmentation's mode is forced to closed loop (open loop has
    /// nothing to follow).
    pub fn new(roi: Rect, mut params: TrackerParams) -> Self {
        params.segment.mode = ThresholdMode::ClosedLoop;
        Self {
            roi,
            params,
            tracks: Vec::new(),
            next_id: 1,
            frames: 0,
            dim_light: None,
        }
    }

    pub fn roi(&self) -> Rect {
        self.roi
    }

    /// The closed loop's interval width.
    pub fn width(&self) -> u8 {
        self.params.segment.width
    }

    /// Follows the objects into the next frame. A cancelled step may leave some tracks moved
    /// and others not: its stream is over, so nobody steps this tracker again.
    pub fn step(&mut self, frame: &Mat, cancel: &Cancel) -> Result<TrackStep, VisionError> {
        if self.dim_light.is_some()
            && dim_light_due(frame, self.roi, &self.params.segment)?.is_none()
        {
            self.dim_light = None;
        }
        let segment = self.segment_params();
        let (statistics, plane) = measure(frame, self.roi, &segment, cancel)?;
        let mut objects = Vec::new();
        let mut lost_lock = false;
        for track in &mut self.tracks {
            cancel.check()?;
            let limits = DescentLimits {
                // Without refinement each track keeps the width it was found at.
                widths: if segment.refine_width {
                    (segment.width / 4).max(3)..=refinement_limit(segment.width)
                } else {
                    track.width..=track.width
                },
                min_area_px: segment.minima.min_area_px,
                max_iterations: self.params.max_iterations,
            };
            let held = match descend(&statistics, track.start, track.width, &limits) {
                Some(optimum) => {
                    let roi = self.roi;
                    let found = interval_components(
                        &plane,
                        optimum.start,
                        optimum.width,
                        segment.min_object_area_px,
                    )?
                    .into_iter()
                    .map(|component| (component.bbox + roi.tl(), component))
                    .filter(|(bbox, _)| !super::pipeline::touches_border(*bbox, roi))
                    .max_by_key(|(bbox, _)| (*bbox & track.bbox).area())
                    .filter(|(bbox, _)| (*bbox & track.bbox).area() > 0);
                    found
                        .map(|(_, component)| {
                            interval_object(&plane, &component, optimum.start, optimum.width)
                        })
                        .transpose()?
                        .map(|object| (optimum, object))
                }
                None => None,
            };
            match held {
                Some((optimum, object)) => {
                    track.start = optimum.start;
                    track.width = optimum.width;
                    track.bbox = object.bbox;
                    track.misses = 0;
                    objects.push(TrackedCandidate {
                        id: track.id,
                        candidate: Candidate {
                            object,
                            uncertainty: Some(optimum.uncertainty),
                        },
                        iterations: optimum.iterations,
                        locked: true,
                    });
                }
                None => {
                    track.misses += 1;
                    lost_lock = true;
                }
            }
        }
        let due = self.params.resweep_every > 0
            && self
                .frames
                .is_multiple_of(u64::from(self.params.resweep_every));
        let full_sweep = self.tracks.is_empty() || lost_lock || due;
        if full_sweep {
            cancel.check()?;
            let mut found = segment_measured(&statistics, &plane, self.roi, &segment)?.candidates;
            match &self.dim_light {
                Some(dim_light) => found.retain(|candidate| dim_light.holds(candidate)),
                None if found.is_empty() && objects.is_empty() => {
                    found = self.dim_light_sweep(frame, cancel)?;
                }
                None => {}
            }
            self.acquire(found, &mut objects);
        }
        let max_misses = self.params.max_misses;
        let mut retired = Vec::new();
        self.tracks.retain(|track| {
            let keep = track.misses <= max_misses;
            if !keep {
                retired.push(track.id);
            }
            keep
        });
        self.frames += 1;
        objects.sort_by_key(|object| object.id);
        Ok(TrackStep {
            objects,
            full_sweep,
            retired,
            dim_light: self.dim_light.is_some(),
            segment: self.segment_params(),
        })
    }

    /// What the tracker segments with now: the request's parameters, or the dim-light
    /// attempt's while it holds the objects.
    fn segment_params(&self) -> SegmentParams {
        match &self.dim_light {
            Some(dim_light) => dim_light_params(&self.params.segment, dim_light),
            None => self.params.segment,
        }
    }

    /// The dim-light attempt's sweep of a frame whose full sweep found nothing: what it holds,
    /// and the tracker follows the objects that way from now on; nothing when the ROI is not
    /// dim or the attempt finds nothing either.
    fn dim_light_sweep(
        &mut self,
        frame: &Mat,
        cancel: &Cancel,
    ) -> Result<Vec<Candidate>, VisionError> {
        let Some(dim_light) = dim_light_due(frame, self.roi, &self.params.segment)? else {
            return Ok(Vec::new());
        };
        let relaxed = dim_light_params(&self.params.segment, &dim_light);
        let (statistics, plane) = measure(frame, self.roi, &relaxed, cancel)?;
        let mut found = segment_measured(&statistics, &plane, self.roi, &relaxed)?.candidates;
        found.retain(|candidate| dim_light.holds(candidate));
        if !found.is_empty() {
            self.dim_light = Some(dim_light);
        }
        Ok(found)
    }

    /// Matches a full sweep's objects to the tracks not seen this frame; new ids for the rest.
    fn acquire(&mut self, candidates: Vec<Candidate>, objects: &mut Vec<TrackedCandidate>) {
        for candidate in candidates {
            let object = &candidate.object;
            if objects
                .iter()
                .any(|seen| overlap(seen.candidate.object.bbox, object.bbox) > 0.5)
            {
                continue;
            }
            // Objects do not jump across the image between frames, but their hue may, when
            // the light changes at once: the place decides, the hue only breaks ties.
            let centre =
                |start: u8, width: u8| ((u16::from(start) + u16::from(width) / 2) % 180) as u8;
            let matched = self
                .tracks
                .iter_mut()
                .filter(|track| track.misses > 0 && overlap(track.bbox, object.bbox) > 0.5)
                .min_by_key(|track| {
                    (
                        std::cmp::Reverse((track.bbox & object.bbox).area()),
                        hue_distance(
                            centre(track.start, track.width),
                            centre(object.start, object.width),
                        ),
                    )
                });
            let id = match matched {
                Some(track) => {
                    track.start = object.start;
                    track.width = object.width;
                    track.bbox = object.bbox;
                    track.misses = 0;
                    track.id
                }
                None => {
                    let id = self.next_id;
                    self.next_id += 1;
                    self.tracks.push(Track {
                        id,
                        start: object.start,
                        width: object.width,
                        bbox: object.bbox,
                        misses: 0,
                    });
                    id
                }
            };
            objects.push(TrackedCandidate {
                id,
                candidate,
                iterations: 0,
                locked: false,
            });
        }
    }
}
