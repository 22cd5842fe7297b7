//! A video's plan: the route (visits and transitions with their frame ranges), each visit's
//! fixations, each transition's walk, and the lighting. The plan *is* the ground truth; the
//! renderer only turns it into pixels. Everything here is a pure function of the world, the
//! video index and the frame rate.
use egomap_format::{Segment, SegmentKind};

use crate::rng::{key, smooth_noise, Rng};
use crate::world::World;

/// Seconds of speed ramp at each end of a walk (starting and stopping).
pub(crate) const WALK_RAMP_S: f64 = 0.5;
/// Seconds over which head jitter fades in at the start of a visit and bob fades in and
/// out of a walk (so segments join without jumps).
const ENVELOPE_S: f64 = 0.6;
/// Seconds during which the departed station's view dissolves into the corridor.
pub(crate) const DEPART_DISSOLVE_S: f64 = 0.8;

/// Lighting of a visit: exposure (linear gain) and white balance (B, G, R gains).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Light {
    pub exposure: f64,
    pub wb: [f64; 3],
}

impl Light {
    pub(crate) fn lerp(&self, other: &Light, a: f64) -> Light {
        let l = |x: f64, y: f64| x + (y - x) * a;
        Light {
            // Interpolate exposure in log space: the eye (and auto-exposure) works in stops.
            exposure: (l(self.exposure.ln(), other.exposure.ln())).exp(),
            wb: [
                l(self.wb[0], other.wb[0]),
                l(self.wb[1], other.wb[1]),
                l(self.wb[2], other.wb[2]),
            ],
        }
    }
}

/// Where the head points during a visit: panorama units and radians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Gaze {
    pub x: f64,
    pub y: f64,
    pub roll: f64,
    /// Magnification (leaning in > 1); stays within a percent of 1.
    pub zoom: f64,
}

/// One fixation: the head rests near a view from `start` to `end` (seconds from the start
/// of the visit), then a saccade-like pan moves it to the next fixation.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Fixation {
    pub view: usize,
    pub start: f64,
    pub end: f64,
    pub target: Gaze,
}

/// An occluding hand entering the bottom of the frame during a visit.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Hand {
    pub start: f64,
    pub end: f64,
    /// Horizontal position of the hand, fraction of the frame width.
    pub x: f64,
    /// Size, fraction of the frame height.
    pub size: f64,
    /// Skin colour, B, G, R.
    pub colour: [f64; 3],
}

#[derive(Clone, Debug, PartialEq)]
pub(crate) struct VisitPlan {
    pub station: usize,
    pub start: u64,
    /// Inclusive.
    pub end: u64,
    pub fixations: Vec<Fixation>,
    pub light: Light,
    pub hands: Vec<Hand>,
    key: u64,
}

#[derive(Clone, Debug, PartialEq)]
pub(crate) struct TransitionPlan {
    pub from: usize,
    pub to: usize,
    pub start: u64,
    /// Inclusive.
    pub end: u64,
    /// Metres walked.
    pub distance: f64,
    /// Cruising speed, m/s.
    pub speed: f64,
    /// Walk duration, seconds (frames / fps).
    pub duration: f64,
    pub step_hz: f64,
    pub bob_m: f64,
    pub sway_m: f64,
    /// Constant heading offset of the head from the walking direction: puts the focus of
    /// expansion a little off the image centre.
    pub heading: (f64, f64),
    /// The corridor (the unordered station pair) and whether it is walked backwards.
    pub corridor: (usize, usize),
    pub reversed: bool,
    pub light_from: Light,
    pub light_to: Light,
    key: u64,
}

#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Part {
    Visit(VisitPlan),
    Transition(TransitionPlan),
}

impl Part {
    pub(crate) fn end(&self) -> u64 {
        match self {
            Part::Visit(v) => v.end,
            Part::Transition(t) => t.end,
        }
    }
}

/// What the camera does at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Pose {
    /// Looking into a station's panorama.
    Look { station: usize, gaze: Gaze },
    /// Walking down a corridor.
    Walk(WalkPose),
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct WalkPose {
    /// Camera position: x (right), y (down), z (forward), metres.
    pub pos: [f64; 3],
    /// Yaw, pitch, roll, radians.
    pub rot: [f64; 3],
    /// Opacity of the departed view (a plane 'arrive distance' ahead of the start point).
    pub depart_alpha: f64,
    pub depart: (usize, Gaze),
    /// Destination station and its first view's gaze (the corridor's end wall).
    pub arrive: (usize, Gaze),
    pub distance: f64,
    pub corridor: (usize, usize),
    pub reversed: bool,
}

/// Ground truth of one frame.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FrameTruth {
    /// Frame index.
    pub frame: u64,
    /// Visit or transition.
    pub kind: SegmentKind,
    /// Station index (visits only).
    pub station: Option<usize>,
    /// View index within the station (visits only): the view being fixated, switching at
    /// the middle of each pan.
    pub view: Option<usize>,
}

/// The whole plan of one video.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Plan {
    pub fps: f64,
    pub frames: u64,
    pub parts: Vec<Part>,
}

fn smoothstep(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// Minimum-jerk profile: the smooth, bell-shaped velocity of a head or eye movement.
fn min_jerk(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
}

fn day_light(world: &World, video: u32) -> Light {
    let mut r = Rng::new(world.seed, "day", video as u64);
    let l = &world.lighting;
    let wb = [0; 3].map(|_| (1.0 + l.day_wb_sd * r.normal()).clamp(0.6, 1.4));
    Light {
        exposure: (l.day_exposure_sd * r.normal()).exp(),
        wb,
    }
}

/// The station sequence of a long route: `steps` transitions from `start`, drawn from the
/// world's chain with the route stream of video `video` (used by tests of the chain).
pub fn sample_route(world: &World, video: u32, steps: usize) -> Vec<usize> {
    let mut r = Rng::new(world.seed, "chain", video as u64);
    let mut s = world.start_station;
    let mut out = Vec::with_capacity(steps + 1);
    out.push(s);
    for _ in 0..steps {
        s = r.categorical(&world.transitions[s]);
        out.push(s);
    }
    out
}

impl Plan {
    /// Plans video `video` of `world` at `fps` for `frames` frames.
    pub(crate) fn new(world: &World, video: u32, fps: f64, frames: u64) -> Plan {
        let b = &world.behaviour;
        let l = &world.lighting;
        // Separate streams: the station sequence, durations/lights, and each segment's
        // motion, so changing one does not reshuffle the others.
        let mut chain = Rng::new(world.seed, "chain", video as u64);
        let mut r = Rng::new(world.seed, "route", video as u64);
        let day = day_light(world, video);
        let mut parts = Vec::new();
        let mut station = world.start_station;
        let mut frame: u64 = 0;
        let mut visit_index = 0u64;
        let mut pending_transition: Option<TransitionPlan> = None;
        while frame < frames {
            let st = &world.stations[station];
            let dwell = r
                .log_normal(st.dwell_median_s, b.dwell_log_sd)
                .clamp(b.dwell_min_s, b.dwell_max_s);
            let n = ((dwell * fps).round() as u64).max(1);
            let mut exposure =
                st.brightness * day.exposure * (l.visit_exposure_sd * r.normal()).exp();
            let u = r.f64();
            if u < l.dim_probability {
                exposure *= r.range(0.35, 0.55);
            } else if u < l.dim_probability + l.bright_probability {
                exposure *= r.range(1.6, 2.2);
            }
            let wb = [0, 1, 2].map(|c| {
                (st.tint[c] * day.wb[c] * (1.0 + l.visit_wb_sd * r.normal())).clamp(0.5, 1.6)
            });
            let light = Light { exposure, wb };
            let habit_weights: Vec<f64> = st.habits.iter().map(|h| h.weight).collect();
            let habit = r.categorical(&habit_weights);
            let vkey = key(world.seed, "visit", video as u64, visit_index);
            let end = (frame + n - 1).min(frames - 1);
            let visit = plan_visit(world, station, habit, n as f64 / fps, vkey, light);
            if let Some(mut t) = pending_transition.take() {
                t.light_to = light;
                parts.push(Part::Transition(t));
            }
            parts.push(Part::Visit(VisitPlan {
                start: frame,
                end,
                ..visit
            }));
            frame += n;
            visit_index += 1;
            if frame >= frames {
                break;
            }
            // The next station and the walk there.
            let next = chain.categorical(&world.transitions[station]);
            let distance = world.corridor_lengths[station][next];
            let speed = (b.walk_speed_mps + b.walk_speed_sd * r.normal()).clamp(0.8, 2.0);
            let duration =
                (distance / speed + WALK_RAMP_S).clamp(b.transition_min_s, b.transition_max_s);
            let tn = ((duration * fps).round() as u64).max(2);
            let duration = tn as f64 / fps;
            let tkey = key(world.seed, "walk", video as u64, visit_index);
            let mut w = Rng::new(tkey, "walk", 0);
            let light_from = light;
            pending_transition = Some(TransitionPlan {
                from: station,
                to: next,
                start: frame,
                end: (frame + tn - 1).min(frames - 1),
                distance,
                speed: distance / (duration - WALK_RAMP_S),
                duration,
                step_hz: w.range(1.7, 2.1),
                bob_m: w.range(0.015, 0.03),
                sway_m: w.range(0.015, 0.03),
                heading: (w.range(-0.05, 0.05), w.range(-0.035, 0.035)),
                corridor: (station.min(next), station.max(next)),
                reversed: next < station,
                light_from,
                light_to: light_from,
                key: tkey,
            });
            frame += tn;
            // The walk ends facing the next visit's first view (its end wall shows it).
            station = next;
        }
        if let Some(t) = pending_transition.take() {
            parts.push(Part::Transition(t));
        }
        Plan { fps, frames, parts }
    }

    /// Index of the part containing `frame`.
    pub(crate) fn part_index(&self, frame: u64) -> usize {
        self.parts
            .partition_point(|p| p.end() < frame)
            .min(self.parts.len().saturating_sub(1))
    }

    /// The ground-truth segments (annotation CSV rows).
    pub(crate) fn segments(&self, world: &World) -> Vec<Segment> {
        self.parts
            .iter()
            .map(|p| match p {
                Part::Visit(v) => Segment {
                    start_frame: v.start,
                    end_frame: v.end,
                    kind: SegmentKind::Visit,
                    label: Some(world.stations[v.station].name.clone()),
                },
                Part::Transition(t) => Segment {
                    start_frame: t.start,
                    end_frame: t.end,
                    kind: SegmentKind::Transition,
                    label: None,
                },
            })
            .collect()
    }

    /// Ground truth of `frame`.
    pub(crate) fn truth(&self, frame: u64) -> FrameTruth {
        let part = &self.parts[self.part_index(frame)];
        match part {
            Part::Visit(v) => {
                let t = (frame - v.start) as f64 / self.fps;
                FrameTruth {
                    frame,
                    kind: SegmentKind::Visit,
                    station: Some(v.station),
                    view: Some(v.view_at(t)),
                }
            }
            Part::Transition(_) => FrameTruth {
                frame,
                kind: SegmentKind::Transition,
                station: None,
                view: None,
            },
        }
    }

    /// The camera pose at `frame` + `dt` seconds (dt within about half a frame: the
    /// shutter interval), within the frame's own part.
    pub(crate) fn pose(&self, world: &World, frame: u64, dt: f64) -> Pose {
        let i = self.part_index(frame);
        match &self.parts[i] {
            Part::Visit(v) => {
                let t = (frame - v.start) as f64 / self.fps + dt;
                Pose::Look {
                    station: v.station,
                    gaze: v.gaze_at(t),
                }
            }
            Part::Transition(tr) => {
                // Half a frame in: neither end of a walk repeats a visit frame exactly.
                let t = ((frame - tr.start) as f64 + 0.5) / self.fps + dt;
                let depart = match i.checked_sub(1).map(|k| &self.parts[k]) {
                    Some(Part::Visit(v)) => (
                        v.station,
                        v.gaze_at((v.end + 1 - v.start) as f64 / self.fps),
                    ),
                    _ => (tr.from, first_gaze(world, tr.from)),
                };
                let arrive = match self.parts.get(i + 1) {
                    Some(Part::Visit(v)) => (v.station, v.fixations[0].target),
                    _ => (tr.to, first_gaze(world, tr.to)),
                };
                Pose::Walk(tr.pose_at(t, depart, arrive))
            }
        }
    }

    /// Lighting at `frame`.
    pub(crate) fn light(&self, frame: u64) -> Light {
        match &self.parts[self.part_index(frame)] {
            Part::Visit(v) => v.light,
            Part::Transition(t) => {
                let a = ((frame - t.start) as f64 + 0.5) / self.fps / t.duration;
                t.light_from.lerp(&t.light_to, smoothstep(a))
            }
        }
    }

    /// Hands visible at `frame` (visits only).
    pub(crate) fn hands(&self, frame: u64) -> Vec<(Hand, f64)> {
        match &self.parts[self.part_index(frame)] {
            Part::Visit(v) => {
                let t = (frame - v.start) as f64 / self.fps;
                v.hands
                    .iter()
                    .filter(|h| t >= h.start && t <= h.end)
                    .map(|h| {
                        // Rises in, stays, drops out: a smooth 0..1 presence.
                        let p = smoothstep((t - h.start) / 0.6) * smoothstep((h.end - t) / 0.6);
                        (h.clone(), p)
                    })
                    .collect()
            }
            Part::Transition(_) => Vec::new(),
        }
    }
}

fn first_gaze(world: &World, station: usize) -> Gaze {
    let v = &world.stations[station].views[0];
    Gaze {
        x: v.x,
        y: v.y,
        roll: 0.0,
        zoom: 1.0,
    }
}

/// Plans the fixations of a visit of `duration` seconds. The first fixation is on a view of
/// the habit, exactly where the corridor's end wall showed it.
fn plan_visit(
    world: &World,
    station: usize,
    habit: usize,
    duration: f64,
    vkey: u64,
    light: Light,
) -> VisitPlan {
    let st = &world.stations[station];
    let b = &world.behaviour;
    let mut r = Rng::new(vkey, "fixations", 0);
    let views = &st.habits[habit].views;
    let easy_tour = world.kind == crate::WorldKind::Easy;
    // Easy worlds: the first pass tours every view of the habit (all views), so each
    // visit sees them all; its fixations shrink to fit short visits.
    let mut tour: Vec<usize> = views.clone();
    r.shuffle(&mut tour);
    let first = tour.remove(0);
    let pan_time = |a: &Gaze, b: &Gaze| 0.2 + 0.28 * ((a.x - b.x).hypot(a.y - b.y)).min(3.0);

    let target_of = |r: &mut Rng, v: usize, first: bool| -> Gaze {
        let view = &st.views[v];
        if first {
            // Arrival: exactly the corridor's end wall.
            return Gaze {
                x: view.x,
                y: view.y,
                roll: 0.0,
                zoom: 1.0,
            };
        }
        let roll = if r.chance(b.roll_probability) {
            r.range(5.0, 10.0).to_radians() * if r.chance(0.5) { 1.0 } else { -1.0 }
        } else {
            1.5f64.to_radians() * r.normal()
        };
        // Occasionally look down (reading at the desk) or up.
        let tilt = if r.chance(0.12) {
            r.range(0.06, 0.12) * if r.chance(0.7) { 1.0 } else { -1.0 }
        } else {
            0.0
        };
        Gaze {
            x: view.x + 0.035 * r.normal(),
            y: view.y + 0.025 * r.normal() + tilt,
            roll,
            zoom: 1.0,
        }
    };

    let mut fixations = Vec::new();
    let mut t = 0.0;
    let mut current = first;
    let mut target = target_of(&mut r, first, true);
    let mut k = 0usize;
    loop {
        let median = st.views[current].fixation_s;
        let mut dwell = r
            .log_normal(median, b.fixation_log_sd)
            .max(b.fixation_min_s);
        if easy_tour && k <= tour.len() {
            // Leave room for the rest of the tour within 90 % of the visit.
            let remaining = (tour.len() - k + 1) as f64;
            let budget = (0.9 * duration - t - (tour.len() - k) as f64 * 0.6) / remaining;
            dwell = dwell.min(budget).max(0.5);
        }
        fixations.push(Fixation {
            view: current,
            start: t,
            end: t + dwell,
            target,
        });
        t += dwell;
        if t >= duration {
            break;
        }
        let next = if k < tour.len() && easy_tour {
            tour[k]
        } else if views.len() == 1 {
            views[0]
        } else {
            loop {
                let v = views[r.below(views.len())];
                if v != current {
                    break v;
                }
            }
        };
        let next_target = target_of(&mut r, next, false);
        t += pan_time(&target, &next_target);
        current = next;
        target = next_target;
        k += 1;
    }
    let mut hands = Vec::new();
    let hand_p = if world.kind == crate::WorldKind::Hard {
        0.35
    } else {
        0.1
    };
    if r.chance(hand_p) && duration > 8.0 {
        let len = r.range(1.5, 5.0).min(duration / 3.0);
        let start = r.range(1.0, duration - len - 1.0);
        let tone = r.range(0.6, 1.0);
        hands.push(Hand {
            start,
            end: start + len,
            x: r.range(0.2, 0.8),
            size: r.range(0.25, 0.45),
            colour: [120.0 * tone, 150.0 * tone, 200.0 * tone],
        });
    }
    VisitPlan {
        station,
        start: 0,
        end: 0,
        fixations,
        light,
        hands,
        key: vkey,
    }
}

impl VisitPlan {
    fn fixation_at(&self, t: f64) -> usize {
        self.fixations
            .partition_point(|f| f.start <= t)
            .saturating_sub(1)
    }

    /// The view being attended at `t` seconds into the visit: a pan's frames belong to the
    /// view it leaves until the middle of the pan, then to the view it reaches.
    pub(crate) fn view_at(&self, t: f64) -> usize {
        let k = self.fixation_at(t);
        let f = &self.fixations[k];
        match self.fixations.get(k + 1) {
            Some(next) if t > f.end && t >= 0.5 * (f.end + next.start) => next.view,
            _ => f.view,
        }
    }

    /// Head direction at `t` seconds into the visit.
    pub(crate) fn gaze_at(&self, t: f64) -> Gaze {
        let k = self.fixation_at(t);
        let f = &self.fixations[k];
        let base = match self.fixations.get(k + 1) {
            Some(next) if t > f.end => {
                let u = min_jerk((t - f.end) / (next.start - f.end));
                let a = &f.target;
                let b = &next.target;
                Gaze {
                    x: a.x + (b.x - a.x) * u,
                    y: a.y + (b.y - a.y) * u,
                    roll: a.roll + (b.roll - a.roll) * u,
                    zoom: 1.0,
                }
            }
            _ => f.target,
        };
        // Head jitter: slow drift, sway and a little tremor, all smooth noise (a pure
        // function of time), fading in over the first moments of the visit.
        let env = smoothstep(t / ENVELOPE_S);
        let k = self.key;
        let n = |i: u64, freq: f64| smooth_noise(crate::rng::mix(k ^ i), t * freq);
        Gaze {
            x: base.x + env * (0.012 * n(1, 0.25) + 0.004 * n(2, 1.3) + 0.0008 * n(3, 9.0)),
            y: base.y + env * (0.008 * n(4, 0.3) + 0.003 * n(5, 1.1) + 0.0008 * n(6, 8.0)),
            roll: base.roll
                + env * (0.6f64.to_radians() * n(7, 0.4) + 0.15f64.to_radians() * n(8, 3.0)),
            // Leaning in and out by under a percent over seconds: expansion stays ≈ 1.
            zoom: 1.0 + env * 0.006 * n(9, 0.12),
        }
    }
}

impl TransitionPlan {
    /// Camera position along the walk at `t` seconds: smooth start and stop, constant
    /// speed between, reaching `distance` at `duration`.
    fn z_at(&self, t: f64) -> f64 {
        let r = WALK_RAMP_S;
        let v = self.speed;
        let ramp_dist = |t: f64| {
            let u = (t / r).clamp(0.0, 1.0);
            v * r * (u * u * u - 0.5 * u * u * u * u)
        };
        let t = t.clamp(0.0, self.duration);
        if t < r {
            ramp_dist(t)
        } else if t > self.duration - r {
            self.distance - ramp_dist(self.duration - t)
        } else {
            v * (0.5 * r + (t - r))
        }
    }

    fn pose_at(&self, t: f64, depart: (usize, Gaze), arrive: (usize, Gaze)) -> WalkPose {
        let tau = std::f64::consts::TAU;
        let env = smoothstep(t / ENVELOPE_S) * smoothstep((self.duration - t) / ENVELOPE_S);
        let k = self.key;
        let n = |i: u64, freq: f64| smooth_noise(crate::rng::mix(k ^ i), t * freq);
        let ph = (k % 1000) as f64 / 1000.0 * tau;
        let step = tau * self.step_hz * t + ph;
        let stride = 0.5 * step;
        // Vertical bob twice per stride, lateral sway once; the head counter-rotates a little.
        let x = env * self.sway_m * stride.sin();
        let y = env * self.bob_m * step.sin();
        let yaw = env
            * (self.heading.0
                + 0.6f64.to_radians() * stride.sin()
                + 2.0f64.to_radians() * n(1, 0.3));
        let pitch = env
            * (self.heading.1
                + 0.5f64.to_radians() * (step + 1.2).sin()
                + 1.0f64.to_radians() * n(2, 0.25));
        let roll =
            env * (0.8f64.to_radians() * (stride + 0.4).sin() + 0.5f64.to_radians() * n(3, 0.2));
        WalkPose {
            pos: [x, y, self.z_at(t)],
            rot: [yaw, pitch, roll],
            depart_alpha: 1.0 - smoothstep(t / DEPART_DISSOLVE_S),
            depart,
            arrive,
            distance: self.distance,
            corridor: self.corridor,
            reversed: self.reversed,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn walk_reaches_the_end_smoothly() {
        let w = World::preset("easy-5", 1).unwrap();
        let plan = Plan::new(&w, 0, 25.0, 25 * 600);
        let t = plan
            .parts
            .iter()
            .find_map(|p| match p {
                Part::Transition(t) => Some(t.clone()),
                _ => None,
            })
            .unwrap();
        assert!((t.z_at(t.duration) - t.distance).abs() < 1e-9);
        assert!(t.z_at(0.0).abs() < 1e-12);
        let mut prev = 0.0;
        for i in 1..=1000 {
            let z = t.z_at(t.duration * i as f64 / 1000.0);
            assert!(z >= prev - 1e-12);
            assert!(z - prev <= t.speed * t.duration / 1000.0 + 1e-9);
            prev = z;
        }
    }

    #[test]
    fn segments_tile_the_video() {
        let w = World::preset("hard-8", 2).unwrap();
        let plan = Plan::new(&w, 1, 25.0, 25 * 900);
        let segs = plan.segments(&w);
        assert_eq!(segs[0].start_frame, 0);
        assert_eq!(segs.last().unwrap().end_frame, 25 * 900 - 1);
        for pair in segs.windows(2) {
            assert_eq!(pair[0].end_frame + 1, pair[1].start_frame);
            assert_ne!(pair[0].kind, pair[1].kind);
        }
    }
}
