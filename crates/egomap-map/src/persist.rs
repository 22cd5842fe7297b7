//! Saving and loading a map (bincode, serde), and the JSON export for people.
//!
//! The map is the payload (the container's preamble) of a `.egm` file, and its layout is
//! numbered by the file's version, [`egomap_format::FileKind::version`] for maps, which the
//! container writes in the header. Version 3 added [`MapParams::revise`],
//! [`MapParams::margin_growth`] and the visit log; versions 1 and 2 (the container's own
//! changes) hold the layout before it, read by [`Map::from_payload`] as a map that behaves
//! exactly as it did: revision off, no margin growth, no visit log. Version 4 added
//! [`MapParams::detector`] (where the detector rates come from); version 3 maps read as
//! `Fixed`, the rates they were made with.

use serde::{Deserialize, Serialize, Serializer};

use crate::counts::Counts;
use crate::map::{
    Appearance, LoggedVisit, MapData, Previous, Station, StationId, ViewId, VisitRecord,
};
use crate::{
    DetectorRates, Error, Map, MapParams, NewStationThreshold, Result, Revise, WeightStorage,
};

/// The map file version this build writes ([`Map::to_bytes`], and the container for
/// [`egomap_format::FileKind::Map`]) and the newest [`Map::from_payload`] reads.
pub const MAP_FILE_VERSION: u32 = 4;

// The container writes maps with its version for the kind; the payload must be that layout.
const _: () = assert!(
    MAP_FILE_VERSION == egomap_format::FileKind::Map.version(),
    "the container's map version and the map payload's layout disagree"
);

/// Decoding refuses to allocate beyond this: 16 GiB is far above any real map (a map with
/// 10,000 views at D = 10,000 is 800 MB) and stops a corrupt length from exhausting memory.
const DECODE_LIMIT: usize = 1 << 34;

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<DECODE_LIMIT>()
}

/// [`MapParams`] as map file versions 1 and 2 saved them (bincode is not self-describing:
/// the fields and their order are the layout).
#[derive(Deserialize)]
struct MapParamsV2 {
    p_detect: f64,
    p_reject: f64,
    new_station: NewStationThreshold,
    transition_prior_count: f64,
    min_view_updates: u64,
    one_view_per_station: bool,
    storage: WeightStorage,
    top_k: usize,
}

/// The saved map of versions 1 and 2: [`MapData`] without the visit log. The stations,
/// counts and appearances are the current types: their layout has not changed since (a
/// change to them needs its own copy here; `fixtures/map-v2` holds a real file to check).
#[derive(Deserialize)]
struct MapDataV2 {
    params: MapParamsV2,
    vocab_size: usize,
    fingerprint: u64,
    marginals: Vec<f64>,
    stations: Vec<Station>,
    station_counts: Counts,
    global_mean: Appearance,
    video: Option<String>,
    previous: Option<Previous>,
}

impl MapDataV2 {
    /// The same map in version 3's layout, with the parameters that reproduce the old
    /// behaviour: revision off (so no log is kept or needed) and no margin growth.
    fn upgrade(self) -> MapDataV3 {
        let p = self.params;
        MapDataV3 {
            params: MapParamsV3 {
                p_detect: p.p_detect,
                p_reject: p.p_reject,
                new_station: p.new_station,
                transition_prior_count: p.transition_prior_count,
                min_view_updates: p.min_view_updates,
                one_view_per_station: p.one_view_per_station,
                storage: p.storage,
                top_k: p.top_k,
                revise: Revise::Off,
                margin_growth: 0.0,
            },
            vocab_size: self.vocab_size,
            fingerprint: self.fingerprint,
            marginals: self.marginals,
            stations: self.stations,
            station_counts: self.station_counts,
            global_mean: self.global_mean,
            video: self.video,
            previous: self.previous,
            log: Vec::new(),
        }
    }
}

/// [`MapParams`] as map file version 3 saved them: without [`MapParams::detector`].
#[derive(Deserialize)]
struct MapParamsV3 {
    p_detect: f64,
    p_reject: f64,
    new_station: NewStationThreshold,
    transition_prior_count: f64,
    min_view_updates: u64,
    one_view_per_station: bool,
    storage: WeightStorage,
    top_k: usize,
    revise: Revise,
    margin_growth: f64,
}

/// The saved map of version 3: [`MapData`] with [`MapParamsV3`].
#[derive(Deserialize)]
struct MapDataV3 {
    params: MapParamsV3,
    vocab_size: usize,
    fingerprint: u64,
    marginals: Vec<f64>,
    stations: Vec<Station>,
    station_counts: Counts,
    global_mean: Appearance,
    video: Option<String>,
    previous: Option<Previous>,
    log: Vec<LoggedVisit>,
}

impl MapDataV3 {
    /// The same map in the current layout, with its rates fixed: they are the ones it was
    /// made with (versions 1 and 2 arrive here through [`MapDataV2::upgrade`]).
    fn upgrade(self) -> MapData {
        let p = self.params;
        MapData {
            params: MapParams {
                p_detect: p.p_detect,
                p_reject: p.p_reject,
                new_station: p.new_station,
                transition_prior_count: p.transition_prior_count,
                min_view_updates: p.min_view_updates,
                one_view_per_station: p.one_view_per_station,
                storage: p.storage,
                top_k: p.top_k,
                revise: p.revise,
                margin_growth: p.margin_growth,
                detector: DetectorRates::Fixed,
            },
            vocab_size: self.vocab_size,
            fingerprint: self.fingerprint,
            marginals: self.marginals,
            stations: self.stations,
            station_counts: self.station_counts,
            global_mean: self.global_mean,
            video: self.video,
            previous: self.previous,
            log: self.log,
        }
    }
}

/// Decode one value that fills `bytes` exactly.
fn decode_all<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T> {
    let (value, used): (T, usize) = bincode::serde::decode_from_slice(bytes, config())?;
    if used != bytes.len() {
        return Err(Error::CorruptMap(format!(
            "{} trailing bytes after the map",
            bytes.len() - used
        )));
    }
    Ok(value)
}

impl Serialize for Map {
    /// Serialises the saved part of the map, in the layout of [`MAP_FILE_VERSION`]. There is
    /// no `Deserialize`: the layout depends on the file's version, so maps are read with
    /// [`Map::from_payload`]. Fails while a visit is in progress: maps are saved at visit
    /// boundaries.
    fn serialize<S: Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        if self.in_visit() {
            return Err(serde::ser::Error::custom(
                "cannot save a map while a visit is in progress",
            ));
        }
        self.data().serialize(serializer)
    }
}

impl Map {
    /// The map as bincode bytes, layout [`MAP_FILE_VERSION`] (the driver's file container adds
    /// the header, which records the version).
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        if self.in_visit() {
            return Err(Error::VisitState(
                "cannot save a map while a visit is in progress",
            ));
        }
        Ok(bincode::serde::encode_to_vec(self.data(), config())?)
    }

    /// A map from [`Map::to_bytes`] output (this build's layout), checked for consistency.
    pub fn from_bytes(bytes: &[u8]) -> Result<Map> {
        Map::from_payload(MAP_FILE_VERSION, bytes)
    }

    /// A map from the payload of a map file of `version` (its header's
    /// [`egomap_format::Header::format_version`]), checked for consistency. Versions 1 and 2
    /// are converted with revision off, margin growth 0 and no visit log, so that the map
    /// continues exactly as the build that saved it would have; such a map can never be
    /// revised, since the words of its past visits were not kept. Version 3 is converted
    /// with its detector rates fixed (they are the ones it was made with). Other versions (newer
    /// than [`MAP_FILE_VERSION`], or 0) are refused with [`Error::MapVersion`].
    pub fn from_payload(version: u32, bytes: &[u8]) -> Result<Map> {
        let data = match version {
            1 | 2 => decode_all::<MapDataV2>(bytes)?.upgrade().upgrade(),
            3 => decode_all::<MapDataV3>(bytes)?.upgrade(),
            MAP_FILE_VERSION => decode_all::<MapData>(bytes)?,
            found => {
                return Err(Error::MapVersion {
                    found,
                    supported: MAP_FILE_VERSION,
                })
            }
        };
        Map::from_checked_data(data)
    }

    /// A summary for people: stations, visits, E, views with update counts and P.
    pub fn summary(&self) -> MapSummary {
        let d = self.data();
        let prior = d.params.transition_prior_count;
        let m = d.stations.len();
        let ids: Vec<u32> = (0..m as u32).collect();
        let e = d.station_counts.sparse(&ids, prior);
        let matrix = |t: &crate::counts::SparseTrans, ids: &[u32], c: &Counts| -> Vec<Vec<f64>> {
            (0..ids.len())
                .map(|i| {
                    (0..ids.len())
                        .map(|j| t.prob(i, c.get(ids[i], ids[j])))
                        .collect()
                })
                .collect()
        };
        let counts = |ids: &[u32], c: &Counts| -> Vec<Vec<u64>> {
            ids.iter()
                .map(|&a| ids.iter().map(|&b| c.get(a, b)).collect())
                .collect()
        };
        let stations = d
            .stations
            .iter()
            .map(|s| {
                let vids: Vec<u32> = s.views.iter().map(|v| v.id).collect();
                let p = s.view_counts.sparse(&vids, prior);
                StationSummary {
                    id: s.id,
                    visits: s.history.len(),
                    history: s.history.clone(),
                    mean_field_updates: s.mean_field.updates,
                    views: s
                        .views
                        .iter()
                        .map(|v| ViewSummary {
                            id: v.id,
                            updates: v.appearance.updates,
                        })
                        .collect(),
                    view_transition_counts: counts(&vids, &s.view_counts),
                    view_transitions: matrix(&p, &vids, &s.view_counts),
                }
            })
            .collect();
        MapSummary {
            vocab_size: d.vocab_size,
            vocabulary_fingerprint: format!("{:016x}", d.fingerprint),
            params: d.params.clone(),
            stations,
            station_transition_counts: counts(&ids, &d.station_counts),
            station_transitions: matrix(&e, &ids, &d.station_counts),
        }
    }

    /// Write the [`Map::summary`] as pretty JSON.
    pub fn write_json<W: std::io::Write>(&self, writer: W) -> Result<()> {
        serde_json::to_writer_pretty(writer, &self.summary())?;
        Ok(())
    }
}

/// The JSON export of a map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapSummary {
    /// Vocabulary size D.
    pub vocab_size: usize,
    /// The vocabulary fingerprint, hex.
    pub vocabulary_fingerprint: String,
    /// The parameters the map was built with.
    pub params: MapParams,
    /// Every station.
    pub stations: Vec<StationSummary>,
    /// Observed station transition counts, `[from][to]`.
    pub station_transition_counts: Vec<Vec<u64>>,
    /// E with the prior count, `[from][to]`, rows sum to 1.
    pub station_transitions: Vec<Vec<f64>>,
}

/// One station in the JSON export.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StationSummary {
    /// The station id.
    pub id: StationId,
    /// Number of visits.
    pub visits: usize,
    /// Every visit.
    pub history: Vec<VisitRecord>,
    /// Visits folded into the mean-field view (eq 16).
    pub mean_field_updates: u64,
    /// The station's views.
    pub views: Vec<ViewSummary>,
    /// Observed view transition counts, `[from][to]` in `views` order.
    pub view_transition_counts: Vec<Vec<u64>>,
    /// P with the prior count, `[from][to]` in `views` order.
    pub view_transitions: Vec<Vec<f64>>,
}

/// One view in the JSON export.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ViewSummary {
    /// The view id within its station.
    pub id: ViewId,
    /// Frames that updated it (eq 12).
    pub updates: u64,
}
