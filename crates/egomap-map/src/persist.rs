//! Saving and loading a map (bincode, serde), and the JSON export for people.

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::counts::Counts;
use crate::map::{MapData, StationId, ViewId, VisitRecord};
use crate::{Error, Map, MapParams, Result};

/// Decoding refuses to allocate beyond this: 16 GiB is far above any real map (a map with
/// 10,000 views at D = 10,000 is 800 MB) and stops a corrupt length from exhausting memory.
const DECODE_LIMIT: usize = 1 << 34;

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<DECODE_LIMIT>()
}

impl Serialize for Map {
    /// Serialises the saved part of the map. Fails while a visit is in progress: maps are
    /// saved at visit boundaries.
    fn serialize<S: Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        if self.in_visit() {
            return Err(serde::ser::Error::custom(
                "cannot save a map while a visit is in progress",
            ));
        }
        self.data().serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for Map {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> std::result::Result<Map, D::Error> {
        let data = MapData::deserialize(deserializer)?;
        Map::from_checked_data(data).map_err(serde::de::Error::custom)
    }
}

impl Map {
    /// The map as bincode bytes (the lead's file container adds the header).
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        if self.in_visit() {
            return Err(Error::VisitState(
                "cannot save a map while a visit is in progress",
            ));
        }
        Ok(bincode::serde::encode_to_vec(self.data(), config())?)
    }

    /// A map from [`Map::to_bytes`] output, checked for consistency.
    pub fn from_bytes(bytes: &[u8]) -> Result<Map> {
        let (data, used): (MapData, usize) = bincode::serde::decode_from_slice(bytes, config())?;
        if used != bytes.len() {
            return Err(Error::CorruptMap(format!(
                "{} trailing bytes after the map",
                bytes.len() - used
            )));
        }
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
