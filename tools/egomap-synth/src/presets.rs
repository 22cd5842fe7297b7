//! Standard worlds: `easy-N` and `hard-N` for N = 3..=15 stations, generated from a seed.
//! The photos are the ones `tools/scripts/fetch-data.sh` fetches (SPEC §7); generating a
//! world reads no file, rendering it does.
use crate::rng::Rng;
use crate::world::{
    Aliasing, Behaviour, Camera, Habit, Lighting, Patch, PhotoCrop, Piece, Station, View, World,
    WorldKind, WORLD_VERSION,
};
use crate::{Error, Result};

/// The standard worlds the docs and tests use; any `easy-N`/`hard-N` with N in 3..=15 works.
pub const STANDARD_PRESETS: [&str; 4] = ["easy-5", "hard-8", "hard-15", "easy-3"];

/// Large landscape and still-life photographs with texture: station backgrounds.
const BACKGROUNDS: [&str; 15] = [
    "lomiri-16.04/Dragonfly_by_Bolly.jpg",
    "lomiri-16.04/Picture_0B_by_freespace.jpg",
    "lomiri-16.04/Picture_1A_by_freespace.jpg",
    "lomiri-16.04/Wine_by_Jakkub_Mede.jpg",
    "lomiri-16.04/aitzgorri_by_Aitzol_Berasategi.jpg",
    "lomiri-16.04/analogpattern_by_Peter_Nerlich.jpg",
    "lomiri-16.04/friends_by_Aitzol_Berasategi.jpg",
    "lomiri-16.04/greentock_by_Peter_Nerlich.jpg",
    "lomiri-16.04/life_by_Aitzol_Berasategi.jpg",
    "lomiri-16.04/picosdeeuropa_by_Aitzol_Berasategi.jpg",
    "lomiri-16.04/seeding_by_Clements_Engelhardt.jpg",
    "lomiri-16.04/sunset_by_Aitzol_Berasategi.jpg",
    "lomiri-20.04/Kleiber_by_Lukas_Baubkus.jpg",
    "lomiri-16.04/free_by_Peter_Nerlich.jpg",
    "lomiri-20.04/Infinite-Sea_by_Aury88.jpg",
];

/// Objects, posters and screens pasted where views point, with their width / height.
const OBJECTS: [(&str, f64); 30] = [
    ("opencv/HappyFish.jpg", 1.335),
    ("opencv/WindowsLogo.jpg", 1.333),
    ("opencv/aero1.jpg", 1.333),
    ("opencv/aloeL.jpg", 1.155),
    ("opencv/apple.jpg", 1.0),
    ("opencv/baboon.jpg", 1.0),
    ("opencv/blox.jpg", 1.0),
    ("opencv/board.jpg", 1.333),
    ("opencv/building.jpg", 1.447),
    ("opencv/butterfly.jpg", 1.385),
    ("opencv/ela_original.jpg", 1.171),
    ("opencv/fruits.jpg", 1.067),
    ("opencv/home.jpg", 1.333),
    ("opencv/leuvenA.jpg", 1.334),
    ("opencv/licenseplate_motion.jpg", 1.245),
    ("opencv/messi5.jpg", 1.602),
    ("opencv/orange.jpg", 1.0),
    ("opencv/squirrel_cls.jpg", 1.256),
    ("opencv/starry_night.jpg", 1.253),
    ("opencv/stuff.jpg", 1.333),
    ("opencv/box_in_scene.png", 1.333),
    ("opencv/cards.png", 1.333),
    ("opencv/chicky_512.png", 1.0),
    ("opencv/graf1.png", 1.25),
    ("opencv/imageTextN.png", 2.163),
    ("opencv/rubberwhale1.png", 1.505),
    ("opencv/smarties.png", 1.16),
    ("opencv/sudoku.png", 0.991),
    ("opencv/basketball1.png", 1.333),
    ("opencv/Blender_Suzanne1.jpg", 1.333),
];

/// Corridor walls: photos never used in stations (the twins of some station objects: the
/// other view of a stereo pair or sequence, books, a bridge, text, painted stripes).
const CORRIDOR: [&str; 18] = [
    "opencv/left.jpg",
    "opencv/right.jpg",
    "opencv/aero3.jpg",
    "opencv/leuvenB.jpg",
    "opencv/graf3.png",
    "opencv/rubberwhale2.png",
    "opencv/basketball2.png",
    "opencv/aloeR.jpg",
    "opencv/ela_modified.jpg",
    "opencv/text_defocus.jpg",
    "opencv/text_motion.jpg",
    "opencv/Blender_Suzanne2.jpg",
    "lomiri-16.04/Bridge_by_Sander_Klootwijk.jpg",
    "opencv/box.png",
    "opencv/left03.jpg",
    "opencv/left12.jpg",
    "lomiri-20.04/Painting-Colors_by__herobrine7gamer.jpg",
    "lomiri-16.04/umang_by_Abhishek_Mudgal.jpg",
];

const STATION_NAMES: [&str; 15] = [
    "office", "kitchen", "lab", "3d-lab", "printer", "meeting", "library", "workshop", "lobby",
    "canteen", "studio", "seminar", "store", "garden", "porch",
];

const VIEW_NAMES: [&str; 12] = [
    "desk", "screen", "door", "window", "shelf", "board", "poster", "plant", "cabinet", "sink",
    "sofa", "clock",
];

/// Parses "easy-5" / "hard-8".
fn parse(name: &str) -> Option<(WorldKind, usize)> {
    let (kind, n) = name.split_once('-')?;
    let kind = match kind {
        "easy" => WorldKind::Easy,
        "hard" => WorldKind::Hard,
        _ => return None,
    };
    let n: usize = n.parse().ok()?;
    (3..=15).contains(&n).then_some((kind, n))
}

impl World {
    /// The standard world `name` (`easy-N` or `hard-N`, N = 3..=15) generated from `seed`.
    /// Pure: the same name and seed always give the same world.
    pub fn preset(name: &str, seed: u64) -> Result<World> {
        let (kind, n) = parse(name).ok_or_else(|| Error::UnknownPreset(name.to_string()))?;
        let world = round_floats(generate(name, kind, n, seed));
        world.validate()?;
        Ok(world)
    }
}

fn generate(name: &str, kind: WorldKind, n: usize, seed: u64) -> World {
    let hard = kind == WorldKind::Hard;
    let mut rng = Rng::new(seed, name, 0);

    // Background cells: 4 overlapping regions of each photo, shuffled; stations take them
    // in turn so that no two stations show the same region unless aliasing says so.
    let mut cells: Vec<PhotoCrop> = Vec::new();
    for photo in BACKGROUNDS {
        for (cx, cy) in [(0.28, 0.36), (0.72, 0.64), (0.72, 0.36), (0.28, 0.64)] {
            cells.push(PhotoCrop {
                photo: photo.to_string(),
                cx,
                cy,
                scale: 0.62,
                flip: false,
            });
        }
    }
    rng.shuffle(&mut cells);
    for c in cells.iter_mut() {
        c.flip = rng.chance(0.5);
    }
    let mut cells = cells.into_iter();

    let mut objects: Vec<(&str, f64)> = OBJECTS.to_vec();
    rng.shuffle(&mut objects);
    // The first object is the shared one of the main aliasing pair.
    let shared_object = objects.remove(0);
    let mut objects = objects.into_iter();

    let mut stations = Vec::with_capacity(n);
    for (si, &station_name) in STATION_NAMES.iter().enumerate().take(n) {
        let n_views = if hard {
            3 + rng.below(4)
        } else {
            3 + rng.below(2)
        };
        let spacing = rng.range(1.0, 1.3);
        let mut view_names: Vec<&str> = VIEW_NAMES.to_vec();
        rng.shuffle(&mut view_names);
        let mut views = Vec::with_capacity(n_views);
        for (k, &vname) in view_names.iter().enumerate().take(n_views) {
            views.push(View {
                name: vname.to_string(),
                x: 0.7 + k as f64 * spacing + rng.range(-0.1, 0.1),
                y: rng.range(0.42, 0.58),
                fixation_s: rng.range(2.0, 5.0),
            });
        }
        let width = views.last().map_or(2.0, |v| v.x) + 0.7;
        let n_pieces = (width / 1.7).ceil().max(1.0) as usize;
        let mut pieces = Vec::with_capacity(n_pieces);
        for p in 0..n_pieces {
            let x0 = width * p as f64 / n_pieces as f64;
            let x1 = width * (p + 1) as f64 / n_pieces as f64;
            // 60 cells cover 15 stations × 3 pieces; past that, regions repeat flipped.
            let crop = cells.next().unwrap_or_else(|| PhotoCrop {
                photo: BACKGROUNDS[(si * 3 + p) % BACKGROUNDS.len()].to_string(),
                cx: 0.5,
                cy: 0.5,
                scale: 0.9,
                flip: true,
            });
            pieces.push(Piece { crop, x0, x1 });
        }
        let patch_p = if hard { 0.8 } else { 1.0 };
        let mut patches = Vec::new();
        for v in &views {
            if !rng.chance(patch_p) {
                continue;
            }
            let Some((photo, aspect)) = objects.next() else {
                break;
            };
            patches.push(Patch {
                crop: PhotoCrop {
                    photo: photo.to_string(),
                    cx: 0.5,
                    cy: 0.5,
                    scale: 1.0,
                    flip: false,
                },
                cx: v.x + rng.range(-0.08, 0.08),
                cy: v.y + rng.range(-0.05, 0.05),
                height: rng.range(0.22, 0.36),
                aspect,
                framed: rng.chance(0.5),
            });
        }
        let habits = if hard {
            hard_habits(&mut rng, &views)
        } else {
            vec![all_views_habit(&views)]
        };
        let (dwell_lo, dwell_hi, bright_sd, tint_sd) = if hard {
            (15.0, 120.0, 0.25, 0.08)
        } else {
            (20.0, 80.0, 0.1, 0.03)
        };
        stations.push(Station {
            name: station_name.to_string(),
            width,
            pieces,
            patches,
            views,
            habits,
            dwell_median_s: rng.range(dwell_lo, dwell_hi),
            brightness: (bright_sd * rng.normal()).exp(),
            tint: [
                1.0 + tint_sd * rng.normal(),
                1.0 + tint_sd * rng.normal(),
                1.0 + tint_sd * rng.normal(),
            ]
            .map(|t: f64| t.clamp(0.7, 1.3)),
        });
    }

    // Aliasing: the main pair shares a large framed screen in one view each; hard worlds
    // with 8 or more stations add a pair that shares a whole background photo region.
    let mut aliasing = Vec::new();
    let (a, b) = if n >= 4 { (2, 3) } else { (1, 2) };
    for &s in &[a, b] {
        let station = &mut stations[s];
        let v = rng.below(station.views.len());
        let view = &station.views[v];
        // The screen replaces any object at that view.
        let (vx, vy) = (view.x, view.y);
        station.patches.retain(|p| (p.cx - vx).abs() > 0.3);
        station.patches.push(Patch {
            crop: PhotoCrop {
                photo: shared_object.0.to_string(),
                cx: 0.5,
                cy: 0.5,
                scale: 1.0,
                flip: false,
            },
            cx: vx,
            cy: vy,
            height: if hard { 0.42 } else { 0.3 },
            aspect: shared_object.1,
            framed: true,
        });
    }
    aliasing.push(Aliasing {
        stations: [a, b],
        what: format!("screen {}", shared_object.0),
    });
    if hard && n >= 8 {
        let (c, d) = (4, 7);
        let piece = stations[c].pieces[0].crop.clone();
        stations[d].pieces[0].crop = piece.clone();
        aliasing.push(Aliasing {
            stations: [c, d],
            what: format!("background {} at ({}, {})", piece.photo, piece.cx, piece.cy),
        });
    }

    let transitions = habitual_chain(&mut rng, n);
    let mut corridor_lengths = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in i + 1..n {
            // Mostly short corridors, a few long ones: 4.5 to 38 m (about 3 to 27 s).
            let u = rng.f64();
            let l = 4.5 + 33.5 * u * u;
            corridor_lengths[i][j] = l;
            corridor_lengths[j][i] = l;
        }
    }
    let mut corridor_tiles = Vec::new();
    for (k, photo) in CORRIDOR.iter().enumerate() {
        corridor_tiles.push(PhotoCrop {
            photo: photo.to_string(),
            cx: rng.range(0.4, 0.6),
            cy: rng.range(0.4, 0.6),
            scale: rng.range(0.75, 1.0),
            flip: k % 2 == 1,
        });
    }

    World {
        version: WORLD_VERSION,
        name: name.to_string(),
        seed,
        kind,
        stations,
        transitions,
        start_station: 0,
        corridor_lengths,
        corridor_tiles,
        aliasing,
        camera: Camera {
            hfov_deg: 64.0,
            view_height: 0.55,
        },
        behaviour: Behaviour {
            dwell_min_s: 10.0,
            dwell_max_s: 240.0,
            dwell_log_sd: 0.6,
            fixation_log_sd: 0.5,
            fixation_min_s: 0.8,
            walk_speed_mps: 1.4,
            walk_speed_sd: 0.12,
            transition_min_s: 3.0,
            transition_max_s: 30.0,
            roll_probability: if hard { 0.15 } else { 0.05 },
        },
        lighting: if hard {
            Lighting {
                visit_exposure_sd: 0.3,
                visit_wb_sd: 0.06,
                day_exposure_sd: 0.25,
                day_wb_sd: 0.05,
                dim_probability: 0.12,
                bright_probability: 0.08,
            }
        } else {
            Lighting {
                visit_exposure_sd: 0.08,
                visit_wb_sd: 0.02,
                day_exposure_sd: 0.1,
                day_wb_sd: 0.03,
                dim_probability: 0.0,
                bright_probability: 0.0,
            }
        },
    }
}

/// Rounds every real number to 6 decimals, so that `world.json` reads back bit-identical
/// (short decimals parse exactly) and the ground truth of a saved world matches the preset's.
fn round_floats(world: World) -> World {
    fn round(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Number(n) if n.is_f64() => {
                if let Some(x) = n.as_f64().map(|x| (x * 1e6).round() / 1e6) {
                    if let Some(r) = serde_json::Number::from_f64(x) {
                        *n = r;
                    }
                }
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(round),
            serde_json::Value::Object(o) => o.values_mut().for_each(round),
            _ => {}
        }
    }
    serde_json::to_value(&world)
        .ok()
        .and_then(|mut v| {
            round(&mut v);
            serde_json::from_value(v).ok()
        })
        .unwrap_or(world)
}

fn all_views_habit(views: &[View]) -> Habit {
    Habit {
        name: "all".to_string(),
        views: (0..views.len()).collect(),
        weight: 1.0,
    }
}

fn habit_of(views: &[View], mut ids: Vec<usize>, weight: f64) -> Habit {
    ids.sort_unstable();
    ids.dedup();
    Habit {
        name: ids
            .iter()
            .map(|&i| views[i].name.as_str())
            .collect::<Vec<_>>()
            .join("+"),
        views: ids,
        weight,
    }
}

/// Two or three partial habits that together cover every view, plus a rare full tour.
fn hard_habits(rng: &mut Rng, views: &[View]) -> Vec<Habit> {
    let m = views.len();
    let mut order: Vec<usize> = (0..m).collect();
    rng.shuffle(&mut order);
    let half = m.div_ceil(2);
    let mut habits = vec![
        // The main activity: about half the views.
        habit_of(views, order[..half].to_vec(), rng.range(1.0, 2.0)),
        // The rest of the views, with one of the main ones.
        habit_of(views, order[half - 1..].to_vec(), rng.range(0.5, 1.2)),
        // A single-view errand (collect from the printer).
        habit_of(views, vec![order[rng.below(m)]], rng.range(0.2, 0.6)),
    ];
    habits.push(Habit {
        weight: 0.15,
        ..all_views_habit(views)
    });
    habits
}

/// A habitual Markov chain: a random cycle through all stations carries most of the mass
/// (so the chain is irreducible and every station recurs), one secondary successor per
/// station some, and a few rare ones the rest.
fn habitual_chain(rng: &mut Rng, n: usize) -> Vec<Vec<f64>> {
    let mut cycle: Vec<usize> = (0..n).collect();
    rng.shuffle(&mut cycle);
    let mut next = vec![0; n];
    for k in 0..n {
        next[cycle[k]] = cycle[(k + 1) % n];
    }
    let mut rows = vec![vec![0.0; n]; n];
    for i in 0..n {
        let mut others: Vec<usize> = (0..n).filter(|&j| j != i && j != next[i]).collect();
        rng.shuffle(&mut others);
        let row = &mut rows[i];
        row[next[i]] = rng.range(0.45, 0.65);
        if let Some(&second) = others.first() {
            row[second] = rng.range(0.15, 0.3);
        }
        let rare: Vec<usize> = others.iter().skip(1).take(3).copied().collect();
        let rest = 1.0 - row.iter().sum::<f64>();
        if rare.is_empty() {
            // Three stations: primary and secondary share everything.
            row[next[i]] += rest;
        } else {
            let w: Vec<f64> = rare.iter().map(|_| rng.range(0.5, 1.5)).collect();
            let wsum: f64 = w.iter().sum();
            for (&j, &wj) in rare.iter().zip(&w) {
                row[j] = rest * wj / wsum;
            }
        }
        let sum: f64 = row.iter().sum();
        row.iter_mut().for_each(|p| *p /= sum);
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_size_validates() {
        for kind in ["easy", "hard"] {
            for n in 3..=15 {
                let name = format!("{kind}-{n}");
                let w = World::preset(&name, 7).unwrap();
                assert_eq!(w.stations.len(), n);
            }
        }
    }

    #[test]
    fn unknown_presets_are_refused() {
        for bad in ["easy-2", "hard-16", "medium-5", "easy", "easy-x"] {
            assert!(
                matches!(World::preset(bad, 1), Err(Error::UnknownPreset(_))),
                "{bad}"
            );
        }
    }

    #[test]
    fn presets_are_pure_and_seed_dependent() {
        let a = World::preset("hard-8", 1).unwrap();
        assert_eq!(a, World::preset("hard-8", 1).unwrap());
        assert_ne!(a, World::preset("hard-8", 2).unwrap());
    }

    #[test]
    fn aliasing_pairs_share_a_patch_or_a_piece() {
        let w = World::preset("hard-8", 3).unwrap();
        assert_eq!(w.aliasing.len(), 2);
        let [a, b] = w.aliasing[0].stations;
        let shared = w.stations[a]
            .patches
            .iter()
            .any(|p| w.stations[b].patches.iter().any(|q| q.crop == p.crop));
        assert!(shared);
        let [c, d] = w.aliasing[1].stations;
        assert_eq!(w.stations[c].pieces[0].crop, w.stations[d].pieces[0].crop);
    }

    #[test]
    fn hard_habits_cover_every_view_and_easy_has_one_full_habit() {
        for seed in 0..5 {
            let w = World::preset("hard-15", seed).unwrap();
            for s in &w.stations {
                for v in 0..s.views.len() {
                    assert!(s.habits.iter().any(|h| h.views.contains(&v)));
                }
                assert!(s.habits.iter().any(|h| h.views.len() < s.views.len()));
            }
            let e = World::preset("easy-5", seed).unwrap();
            for s in &e.stations {
                assert_eq!(s.habits.len(), 1);
                assert_eq!(s.habits[0].views.len(), s.views.len());
            }
        }
    }

    #[test]
    fn json_round_trip() {
        let w = World::preset("hard-8", 5).unwrap();
        let back: World = serde_json::from_str(&w.to_json()).unwrap();
        assert_eq!(w, back);
    }
}
