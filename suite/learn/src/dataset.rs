//! The policy's training data on disk: recorded triggers (range-image stacks, robot state, the
//! expert's candidate records) in one `safetensors` file with a versioned, checksummed header.
//!
//! Labels are not stored: they are computed when the data is read, with
//! [`lbplanner::augment_records`], for every augmentation shift (41 copies of a sample at the
//! default ±20 columns), so the file stays small and the labelling rule stays in one place.
//!
//! Layout (`N` samples, `M` candidates in all; every tensor little-endian):
//!
//! | tensor | dtype | shape | content |
//! |---|---|---|---|
//! | `images` | F32 | `[N, 3, 16, 90]` | range-image stack, newest first, body frame at the trigger |
//! | `state` | F64 | `[N, 7]` | x, y, z [m], yaw [rad], vx, vy, vz [m/s] (world frame) |
//! | `episode` | U32 | `[N]` | index into the header's `episodes` |
//! | `mission_time_s` | F64 | `[N]` | mission time of the trigger |
//! | `candidate_start` | U64 | `[N + 1]` | sample `i` owns candidates `start[i]..start[i + 1]` |
//! | `candidates` | F64 | `[M, 4]` | azimuth, elevation [rad] at `delta_max_m`, gain, viable (0/1) |
//! | `expert_direction` | F64 | `[N, 2]` | azimuth, elevation of the path the expert chose (NaN: none) |
//! | `novice_direction` | F64 | `[N, 2]` | the same for the novice's path (DAgger samples; else NaN) |
//!
//! The metadata key `tunnelbench` holds the [`Header`] as JSON; its `checksum` is the blake3 of
//! every tensor's name, shape and bytes in the order above, so a truncated or edited file is
//! refused rather than read as garbage.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use lbplanner::policy::{COLS, ROWS};
use lbplanner::{CandidateRecord, LabelConfig, WINDOW_LEN};
use safetensors::{Dtype, SafeTensors, tensor::TensorView};
use serde::{Deserialize, Serialize};

/// The `format` every dataset header carries.
pub const FORMAT: &str = "tunnelbench-lbplanner-dataset";
/// The layout version this build reads and writes.
pub const SCHEMA_VERSION: u32 = 1;
/// Floats of one sample's image stack.
pub const IMAGE_LEN: usize = WINDOW_LEN * ROWS * COLS;
/// The metadata key of the header.
const HEADER_KEY: &str = "tunnelbench";
/// Tensor names in checksum order.
const TENSORS: [&str; 8] = [
    "images",
    "state",
    "episode",
    "mission_time_s",
    "candidate_start",
    "candidates",
    "expert_direction",
    "novice_direction",
];

/// One recorded trigger.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// The range-image stack, `[3, 16, 90]` row-major, newest scan first, in the body frame
    /// of the robot at the trigger.
    pub images: Vec<f32>,
    /// Robot position [m], world frame.
    pub position_m: [f64; 3],
    /// Robot yaw [rad].
    pub yaw_rad: f64,
    /// Robot velocity [m/s], world frame.
    pub velocity_m_s: [f64; 3],
    /// Index into [`Header::episodes`].
    pub episode: u32,
    /// Mission time of the trigger [s].
    pub mission_time_s: f64,
    /// The expert's candidate paths at this trigger, as label records.
    pub candidates: Vec<CandidateRecord>,
    /// Body-frame (azimuth, elevation) [rad] of the path the expert chose, at `delta_max_m`.
    pub expert_direction: Option<[f64; 2]>,
    /// The same for the novice's path (DAgger samples only).
    pub novice_direction: Option<[f64; 2]>,
}

/// A world file the data was recorded in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorldFile {
    /// Scenario name.
    pub name: String,
    /// Scenario file as given.
    pub file: String,
    /// blake3 of the scenario file and the meshes it references.
    pub hash: String,
}

/// One episode the samples came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeInfo {
    /// Index into [`Header::worlds`].
    pub world: usize,
    /// Episode seed.
    pub seed: u64,
    /// Start yaw flown [rad] (the scenario's, turned by the seed).
    pub start_yaw_rad: f64,
    /// Who flew: `expert`, or `dagger-<round>` (the novice, the expert taking over).
    pub source: String,
    /// How the episode ended.
    pub termination: String,
    /// Ground-truth coverage at its end.
    pub coverage_fraction: f64,
    /// Samples it gave.
    pub samples: usize,
    /// Planning iterations.
    pub iterations: usize,
    /// Iterations at which the expert's path was flown instead of the novice's (DAgger).
    pub take_overs: Option<usize>,
}

/// Counts of a dataset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counts {
    /// Recorded samples.
    pub samples: usize,
    /// Candidate records in all.
    pub candidates: usize,
    /// Samples after augmentation (`samples * (2 * max_shift_columns + 1)`).
    pub augmented: usize,
}

/// The dataset's header (metadata key `tunnelbench`, JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Always [`FORMAT`].
    pub format: String,
    /// Layout version ([`SCHEMA_VERSION`]).
    pub schema_version: u32,
    /// Commit of the build that wrote it.
    pub commit: String,
    /// Worlds flown.
    pub worlds: Vec<WorldFile>,
    /// Episodes flown, in sample order.
    pub episodes: Vec<EpisodeInfo>,
    /// The expert's configuration (as the run recorded it).
    pub expert_config: serde_json::Value,
    /// The labelling parameters the candidate records were made with.
    pub labels: LabelConfig,
    /// Counts.
    pub counts: Counts,
    /// blake3 of the tensors (see the module docs).
    pub checksum: String,
}

/// Why a dataset could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not a dataset of this layout (truncated, corrupt, wrong tensors).
    #[error("{path}: not a valid tunnelbench dataset: {reason}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The file is a dataset of another layout version.
    #[error("{path}: dataset schema version {found}, this build reads version {expected}")]
    Version {
        /// The file.
        path: PathBuf,
        /// Its version.
        found: u32,
        /// The version this build reads.
        expected: u32,
    },
    /// The tensors do not match the header's checksum.
    #[error("{path}: checksum mismatch (the file was modified or damaged after it was written)")]
    Checksum {
        /// The file.
        path: PathBuf,
    },
    /// The samples to write are inconsistent.
    #[error("dataset: {0}")]
    Invalid(String),
}

/// One tensor of the layout as written: name, dtype, shape, little-endian bytes.
type RawTensor = (&'static str, Dtype, Vec<usize>, Vec<u8>);

/// Samples with their header.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// The header (counts and checksum are set by [`Dataset::to_bytes`]).
    pub header: Header,
    /// The samples.
    pub samples: Vec<Sample>,
}

fn le_bytes<T: Copy, const N: usize>(
    values: impl Iterator<Item = T>,
    f: fn(T) -> [u8; N],
) -> Vec<u8> {
    values.flat_map(f).collect()
}

fn direction(d: Option<[f64; 2]>) -> [f64; 2] {
    d.unwrap_or([f64::NAN; 2])
}

impl Dataset {
    /// An empty dataset for `worlds` and `episodes` with the expert's config and label rule.
    pub fn new(commit: &str, expert_config: serde_json::Value, labels: LabelConfig) -> Self {
        Dataset {
            header: Header {
                format: FORMAT.into(),
                schema_version: SCHEMA_VERSION,
                commit: commit.into(),
                worlds: Vec::new(),
                episodes: Vec::new(),
                expert_config,
                labels,
                counts: Counts {
                    samples: 0,
                    candidates: 0,
                    augmented: 0,
                },
                checksum: String::new(),
            },
            samples: Vec::new(),
        }
    }

    /// Appends `other`'s episodes and samples (worlds matched by file hash).
    pub fn extend(&mut self, other: Dataset) {
        let world_map: Vec<usize> = other
            .header
            .worlds
            .into_iter()
            .map(
                |w| match self.header.worlds.iter().position(|x| x.hash == w.hash) {
                    Some(i) => i,
                    None => {
                        self.header.worlds.push(w);
                        self.header.worlds.len() - 1
                    }
                },
            )
            .collect();
        let base = self.header.episodes.len() as u32;
        for mut e in other.header.episodes {
            e.world = world_map.get(e.world).copied().unwrap_or(e.world);
            self.header.episodes.push(e);
        }
        self.samples.extend(other.samples.into_iter().map(|mut s| {
            s.episode += base;
            s
        }));
    }

    /// The tensors of the layout, in checksum order.
    fn tensors(&self) -> Result<Vec<RawTensor>, DatasetError> {
        let n = self.samples.len();
        for (i, s) in self.samples.iter().enumerate() {
            if s.images.len() != IMAGE_LEN {
                return Err(DatasetError::Invalid(format!(
                    "sample {i} has {} image values, expected {IMAGE_LEN}",
                    s.images.len()
                )));
            }
            if s.episode as usize >= self.header.episodes.len() {
                return Err(DatasetError::Invalid(format!(
                    "sample {i} names episode {} of {}",
                    s.episode,
                    self.header.episodes.len()
                )));
            }
        }
        let m: usize = self.samples.iter().map(|s| s.candidates.len()).sum();
        let s = &self.samples;
        let mut start = Vec::with_capacity(n + 1);
        let mut acc = 0u64;
        start.push(acc);
        for x in s {
            acc += x.candidates.len() as u64;
            start.push(acc);
        }
        Ok(vec![
            (
                "images",
                Dtype::F32,
                vec![n, WINDOW_LEN, ROWS, COLS],
                le_bytes(
                    s.iter().flat_map(|x| x.images.iter().copied()),
                    f32::to_le_bytes,
                ),
            ),
            (
                "state",
                Dtype::F64,
                vec![n, 7],
                le_bytes(
                    s.iter().flat_map(|x| {
                        let [px, py, pz] = x.position_m;
                        let [vx, vy, vz] = x.velocity_m_s;
                        [px, py, pz, x.yaw_rad, vx, vy, vz]
                    }),
                    f64::to_le_bytes,
                ),
            ),
            (
                "episode",
                Dtype::U32,
                vec![n],
                le_bytes(s.iter().map(|x| x.episode), u32::to_le_bytes),
            ),
            (
                "mission_time_s",
                Dtype::F64,
                vec![n],
                le_bytes(s.iter().map(|x| x.mission_time_s), f64::to_le_bytes),
            ),
            (
                "candidate_start",
                Dtype::U64,
                vec![n + 1],
                le_bytes(start.into_iter(), u64::to_le_bytes),
            ),
            (
                "candidates",
                Dtype::F64,
                vec![m, 4],
                le_bytes(
                    s.iter().flat_map(|x| {
                        x.candidates.iter().flat_map(|c| {
                            [
                                c.azimuth_rad,
                                c.elevation_rad,
                                c.gain,
                                f64::from(u8::from(c.viable)),
                            ]
                        })
                    }),
                    f64::to_le_bytes,
                ),
            ),
            (
                "expert_direction",
                Dtype::F64,
                vec![n, 2],
                le_bytes(
                    s.iter().flat_map(|x| direction(x.expert_direction)),
                    f64::to_le_bytes,
                ),
            ),
            (
                "novice_direction",
                Dtype::F64,
                vec![n, 2],
                le_bytes(
                    s.iter().flat_map(|x| direction(x.novice_direction)),
                    f64::to_le_bytes,
                ),
            ),
        ])
    }

    /// The file's bytes; sets the header's counts and checksum.
    pub fn to_bytes(&mut self) -> Result<Vec<u8>, DatasetError> {
        let tensors = self.tensors()?;
        let shifts = 2 * self.header.labels.max_shift_columns as usize + 1;
        self.header.counts = Counts {
            samples: self.samples.len(),
            candidates: self.samples.iter().map(|s| s.candidates.len()).sum(),
            augmented: self.samples.len() * shifts,
        };
        self.header.checksum = checksum(
            tensors
                .iter()
                .map(|(n, _, shape, b)| (*n, shape.as_slice(), b.as_slice())),
        );
        let header = serde_json::to_string(&self.header)
            .map_err(|e| DatasetError::Invalid(format!("header does not serialize: {e}")))?;
        let views = tensors
            .iter()
            .map(|(name, dtype, shape, bytes)| {
                TensorView::new(*dtype, shape.clone(), bytes)
                    .map(|v| (*name, v))
                    .map_err(|e| DatasetError::Invalid(format!("tensor {name}: {e}")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        safetensors::serialize(
            views,
            Some(HashMap::from([(HEADER_KEY.to_string(), header)])),
        )
        .map_err(|e| DatasetError::Invalid(format!("safetensors: {e}")))
    }

    /// Writes the file atomically (a `.part` file renamed into place).
    pub fn write(&mut self, path: &Path) -> Result<(), DatasetError> {
        let bytes = self.to_bytes()?;
        let io = |source| DatasetError::Io {
            path: path.to_path_buf(),
            source,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let mut part = path.as_os_str().to_owned();
        part.push(".part");
        let part = PathBuf::from(part);
        std::fs::write(&part, &bytes).map_err(io)?;
        std::fs::rename(&part, path).map_err(io)
    }

    /// Reads and checks a dataset file.
    pub fn read(path: &Path) -> Result<Dataset, DatasetError> {
        let bytes = std::fs::read(path).map_err(|source| DatasetError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Dataset::from_bytes(&bytes, path)
    }

    /// Parses and checks a dataset's bytes (`path` names it in errors).
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Dataset, DatasetError> {
        let bad = |reason: String| DatasetError::Format {
            path: path.to_path_buf(),
            reason,
        };
        let (_, meta) = SafeTensors::read_metadata(bytes).map_err(|e| bad(format!("{e}")))?;
        let st = SafeTensors::deserialize(bytes).map_err(|e| bad(format!("{e}")))?;
        let header_json = meta
            .metadata()
            .as_ref()
            .and_then(|m| m.get(HEADER_KEY))
            .ok_or_else(|| bad(format!("no `{HEADER_KEY}` header in the metadata")))?;
        let probe: serde_json::Value =
            serde_json::from_str(header_json).map_err(|e| bad(format!("header: {e}")))?;
        if probe.get("format").and_then(|f| f.as_str()) != Some(FORMAT) {
            return Err(bad(format!("header format is not `{FORMAT}`")));
        }
        let found = probe
            .get("schema_version")
            .and_then(|v| v.as_u64())
            .unwrap_or(0);
        if found != u64::from(SCHEMA_VERSION) {
            return Err(DatasetError::Version {
                path: path.to_path_buf(),
                found: u32::try_from(found).unwrap_or(u32::MAX),
                expected: SCHEMA_VERSION,
            });
        }
        let header: Header =
            serde_json::from_value(probe).map_err(|e| bad(format!("header: {e}")))?;
        let mut views = Vec::with_capacity(TENSORS.len());
        for name in TENSORS {
            let v = st
                .tensor(name)
                .map_err(|e| bad(format!("tensor `{name}`: {e}")))?;
            views.push((name, v));
        }
        let sum = checksum(views.iter().map(|(n, v)| (*n, v.shape(), v.data())));
        if sum != header.checksum {
            return Err(DatasetError::Checksum {
                path: path.to_path_buf(),
            });
        }
        let n = header.counts.samples;
        let m = header.counts.candidates;
        let expect: [(Dtype, Vec<usize>); 8] = [
            (Dtype::F32, vec![n, WINDOW_LEN, ROWS, COLS]),
            (Dtype::F64, vec![n, 7]),
            (Dtype::U32, vec![n]),
            (Dtype::F64, vec![n]),
            (Dtype::U64, vec![n + 1]),
            (Dtype::F64, vec![m, 4]),
            (Dtype::F64, vec![n, 2]),
            (Dtype::F64, vec![n, 2]),
        ];
        for ((name, v), (dtype, shape)) in views.iter().zip(&expect) {
            if v.dtype() != *dtype || v.shape() != shape.as_slice() {
                return Err(bad(format!(
                    "tensor `{name}` is {:?} {:?}, expected {dtype:?} {shape:?}",
                    v.dtype(),
                    v.shape()
                )));
            }
        }
        let data = |i: usize| views[i].1.data();
        let images = from_le(data(0), f32::from_le_bytes);
        let state = from_le(data(1), f64::from_le_bytes);
        let episode = from_le(data(2), u32::from_le_bytes);
        let time = from_le(data(3), f64::from_le_bytes);
        let start = from_le(data(4), u64::from_le_bytes);
        let cands = from_le(data(5), f64::from_le_bytes);
        let expert = from_le(data(6), f64::from_le_bytes);
        let novice = from_le(data(7), f64::from_le_bytes);
        let some = |d: &[f64]| (!d[0].is_nan()).then(|| [d[0], d[1]]);
        let mut samples = Vec::with_capacity(n);
        for i in 0..n {
            let (a, b) = (start[i] as usize, start[i + 1] as usize);
            if a > b || b > m || episode[i] as usize >= header.episodes.len() {
                return Err(bad(format!(
                    "sample {i}: candidate range or episode out of bounds"
                )));
            }
            let st = &state[7 * i..7 * i + 7];
            samples.push(Sample {
                images: images[i * IMAGE_LEN..(i + 1) * IMAGE_LEN].to_vec(),
                position_m: [st[0], st[1], st[2]],
                yaw_rad: st[3],
                velocity_m_s: [st[4], st[5], st[6]],
                episode: episode[i],
                mission_time_s: time[i],
                candidates: cands[4 * a..4 * b]
                    .chunks_exact(4)
                    .map(|c| CandidateRecord {
                        azimuth_rad: c[0],
                        elevation_rad: c[1],
                        gain: c[2],
                        viable: c[3] != 0.0,
                    })
                    .collect(),
                expert_direction: some(&expert[2 * i..2 * i + 2]),
                novice_direction: some(&novice[2 * i..2 * i + 2]),
            });
        }
        if start.last().copied() != Some(m as u64) {
            return Err(bad(
                "candidate_start does not end at the candidate count".into()
            ));
        }
        Ok(Dataset { header, samples })
    }
}

/// Little-endian values of `N` bytes each (the inverse of [`le_bytes`]); the shape check
/// before guarantees whole values.
fn from_le<T, const N: usize>(bytes: &[u8], f: fn([u8; N]) -> T) -> Vec<T> {
    bytes
        .chunks_exact(N)
        .map(|c| {
            let mut a = [0u8; N];
            a.copy_from_slice(c);
            f(a)
        })
        .collect()
}

/// blake3 over every tensor's name, shape and bytes.
fn checksum<'a>(tensors: impl Iterator<Item = (&'a str, &'a [usize], &'a [u8])>) -> String {
    let mut h = blake3::Hasher::new();
    for (name, shape, bytes) in tensors {
        h.update(name.as_bytes());
        for d in shape {
            h.update(&(*d as u64).to_le_bytes());
        }
        h.update(bytes);
    }
    h.finalize().to_hex().to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(i: u32, episode: u32) -> Sample {
        Sample {
            images: (0..IMAGE_LEN)
                .map(|k| (k as f32 * 0.001 + i as f32).fract())
                .collect(),
            position_m: [i as f64, 2.0, 0.5],
            yaw_rad: 0.1 * i as f64,
            velocity_m_s: [0.5, 0.0, 0.0],
            episode,
            mission_time_s: 4.0 * i as f64,
            candidates: (0..i)
                .map(|k| CandidateRecord {
                    azimuth_rad: 0.2 * k as f64,
                    elevation_rad: 0.01,
                    gain: k as f64,
                    viable: k % 3 != 0,
                })
                .collect(),
            expert_direction: Some([0.1, 0.0]),
            novice_direction: (i % 2 == 1).then_some([0.3, -0.1]),
        }
    }

    fn dataset() -> Dataset {
        let mut d = Dataset::new(
            "abc123",
            serde_json::json!({"k": 1}),
            LabelConfig::default(),
        );
        d.header.worlds.push(WorldFile {
            name: "straight".into(),
            file: "scenarios/train/straight.yaml".into(),
            hash: "h".into(),
        });
        for seed in 1..=2 {
            d.header.episodes.push(EpisodeInfo {
                world: 0,
                seed,
                start_yaw_rad: 0.0,
                source: "expert".into(),
                termination: "done".into(),
                coverage_fraction: 0.99,
                samples: 2,
                iterations: 2,
                take_overs: None,
            });
        }
        d.samples = vec![sample(0, 0), sample(3, 0), sample(1, 1), sample(5, 1)];
        d
    }

    #[test]
    fn a_dataset_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("d.safetensors");
        let mut d = dataset();
        d.write(&path).unwrap();
        assert!(!dir.path().join("d.safetensors.part").exists());
        let back = Dataset::read(&path).unwrap();
        assert_eq!(back, d);
        assert_eq!(back.header.counts.samples, 4);
        assert_eq!(back.header.counts.candidates, 9);
        assert_eq!(back.header.counts.augmented, 4 * 41);
    }

    #[test]
    fn truncated_corrupt_and_foreign_files_are_refused() {
        let p = Path::new("d.safetensors");
        let bytes = dataset().to_bytes().unwrap();
        for cut in [0, 7, 100, bytes.len() / 2, bytes.len() - 1] {
            let e = Dataset::from_bytes(&bytes[..cut], p).unwrap_err();
            assert!(matches!(e, DatasetError::Format { .. }), "cut {cut}: {e}");
        }
        let mut flipped = bytes.clone();
        let last = flipped.len() - 3;
        flipped[last] ^= 0x40;
        let e = Dataset::from_bytes(&flipped, p).unwrap_err();
        assert!(matches!(e, DatasetError::Checksum { .. }), "{e}");
        assert!(e.to_string().contains("d.safetensors"));
        // A plain safetensors file without our header.
        let view = TensorView::new(Dtype::F32, vec![1], &[0, 0, 128, 63]).unwrap();
        let foreign = safetensors::serialize([("x", view)], None).unwrap();
        let e = Dataset::from_bytes(&foreign, p).unwrap_err();
        assert!(e.to_string().contains("no `tunnelbench` header"), "{e}");
    }

    #[test]
    fn another_schema_version_is_refused_with_both_versions() {
        let mut d = dataset();
        d.header.schema_version = SCHEMA_VERSION + 1;
        let bytes = d.to_bytes().unwrap();
        let e = Dataset::from_bytes(&bytes, Path::new("old.safetensors")).unwrap_err();
        assert!(matches!(e, DatasetError::Version { found, .. } if found == SCHEMA_VERSION + 1));
    }

    #[test]
    fn extend_renumbers_episodes_and_shares_worlds() {
        let mut a = dataset();
        a.extend(dataset());
        assert_eq!(a.header.worlds.len(), 1);
        assert_eq!(a.header.episodes.len(), 4);
        assert_eq!(a.samples[7].episode, 3);
    }

    #[test]
    fn inconsistent_samples_are_not_written() {
        let mut d = dataset();
        d.samples[0].images.pop();
        assert!(matches!(d.to_bytes(), Err(DatasetError::Invalid(_))));
        let mut d = dataset();
        d.samples[0].episode = 9;
        assert!(matches!(d.to_bytes(), Err(DatasetError::Invalid(_))));
    }
}
