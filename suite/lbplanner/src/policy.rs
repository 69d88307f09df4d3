//! The policy network's tensor contract (names, shapes) and its inference from an ONNX file
//! through `ort`: the pure-Rust tract backend by default, ONNX Runtime with `onnxruntime`.
//!
//! Contract: one input `range_images` `[1, 3, 16, 90]` f32 (the window, newest scan first,
//! values in [0, 1] as [`crate::range_image`] makes them) and three outputs `scores` `[1, 8]`,
//! `offsets` `[1, 8, 2]` (rows [azimuth, elevation] offsets in radians, octant order of
//! [`crate::labels`]) and `reconstruction` `[1, 3, 16, 90]` (training only). A file whose names,
//! element types or shapes differ is refused on load with the file, the tensor, and what was
//! expected and found.
//!
//! Flying needs only `scores` and `offsets`: by default ([`Heads::Flight`]) the reconstruction
//! head is cut from the graph before the engine sees it (the file is checked whole first, and
//! must re-encode losslessly, as the trainer's files do), which removes about a third of
//! tract's time per inference. [`Heads::All`] keeps it (parity checks).
//!
//! `ort` dispatches through one process-wide API table: the first [`OnnxPolicy`] of a process
//! chooses the backend ([`Backend`]); asking for another one later is an error, not a silent
//! switch.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ort::session::Session;
use ort::session::builder::GraphOptimizationLevel;
use ort::value::{Tensor, TensorElementType};

use crate::labels::OCTANTS;
use crate::model_info::{TensorInfo, tensor_info};
use crate::range_image::WINDOW_LEN;

/// Laser rows of the network's input images.
pub const ROWS: usize = 16;
/// Azimuth columns of the network's input images.
pub const COLS: usize = 90;
/// Floats in one input: window × rows × columns.
pub const INPUT_LEN: usize = WINDOW_LEN * ROWS * COLS;

/// Name of the input tensor.
pub const INPUT_NAME: &str = "range_images";
/// Shape of the input tensor (batch 1).
pub const INPUT_SHAPE: [usize; 4] = [1, WINDOW_LEN, ROWS, COLS];
/// Names of the output tensors, in the model's output order.
pub const OUTPUT_NAMES: [&str; 3] = ["scores", "offsets", "reconstruction"];
/// Shapes of the output tensors (batch 1), in [`OUTPUT_NAMES`] order.
pub const OUTPUT_SHAPES: [&[usize]; 3] = [&[1, OCTANTS], &[1, OCTANTS, 2], &INPUT_SHAPE];

/// Which inference engine `ort` dispatches to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Backend {
    /// tract, pure Rust, compiled in (the default; nothing to install).
    Tract,
    /// ONNX Runtime loaded at run time from this `libonnxruntime` (feature `onnxruntime`).
    OnnxRuntime(PathBuf),
}

impl std::fmt::Display for Backend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Backend::Tract => write!(f, "tract"),
            Backend::OnnxRuntime(lib) => write!(f, "onnxruntime ({})", lib.display()),
        }
    }
}

/// Why a model could not be loaded or run.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("{path}: cannot read the model: {source}")]
    Io {
        /// The model file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The engine refused the file (not ONNX, unsupported operator, ...).
    #[error("{path}: not a usable ONNX model: {message}")]
    Load {
        /// The model file.
        path: PathBuf,
        /// The engine's message.
        message: String,
    },
    /// The file's inputs or outputs do not match the policy contract.
    #[error("{path}: {kind} `{tensor}`: expected {expected}, found {found}")]
    Contract {
        /// The model file.
        path: PathBuf,
        /// "input", "output" or "weight".
        kind: &'static str,
        /// Tensor name (or position) concerned.
        tensor: String,
        /// What the contract wants.
        expected: String,
        /// What the file has.
        found: String,
    },
    /// The process already runs another backend.
    #[error("backend {requested} requested, but this process already runs {active}")]
    BackendConflict {
        /// Backend asked for now.
        requested: Backend,
        /// Backend chosen by the first model of the process.
        active: Backend,
    },
    /// The backend is not compiled in.
    #[error("backend {0} is not compiled in (build with the `onnxruntime` feature)")]
    Unavailable(Backend),
    /// The backend could not be started (this process then has no usable backend).
    #[error("cannot start backend {backend}: {message}")]
    Backend {
        /// The backend asked for.
        backend: Backend,
        /// What went wrong.
        message: String,
    },
    /// Running the network failed.
    #[error("inference failed: {0}")]
    Inference(String),
    /// The input has the wrong length.
    #[error("input has {found} floats, the network takes {INPUT_LEN}")]
    InputLength {
        /// Floats given.
        found: usize,
    },
}

/// One forward pass's outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyOutputs {
    /// Octant scores.
    pub scores: [f32; OCTANTS],
    /// Octant offsets, rows [azimuth, elevation] [rad].
    pub offsets: [[f32; 2]; OCTANTS],
    /// The reconstructed input, `INPUT_LEN` floats in input order ([`Heads::All`] only).
    pub reconstruction: Option<Vec<f32>>,
}

/// Which of the network's heads a loaded session computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Heads {
    /// `scores` and `offsets`, what flying reads; the training-only reconstruction head is cut
    /// from the graph where the file re-encodes losslessly (the same two outputs, bit for bit
    /// on tract: tested), else the engine runs the whole file and the head is not read.
    #[default]
    Flight,
    /// All three outputs.
    All,
}

/// The backend this process runs, set by the first model loaded, with its installation's error
/// if it failed (then every later load fails with it: `ort` has no API table to run on).
static ACTIVE_BACKEND: OnceLock<(Backend, Option<String>)> = OnceLock::new();
/// The process's one `ort` environment (a backend allows only one per process).
static ENVIRONMENT: OnceLock<Result<ort::environment::Environment, String>> = OnceLock::new();

/// Installs `backend` as the process's `ort` API (once), or checks it is the one installed.
fn activate(backend: &Backend) -> Result<(), ModelError> {
    if matches!(backend, Backend::OnnxRuntime(_)) && !cfg!(feature = "onnxruntime") {
        return Err(ModelError::Unavailable(backend.clone()));
    }
    let (active, failed) = ACTIVE_BACKEND.get_or_init(|| (backend.clone(), install(backend).err()));
    if let Some(message) = failed {
        return Err(ModelError::Backend {
            backend: active.clone(),
            message: message.clone(),
        });
    }
    if active != backend {
        return Err(ModelError::BackendConflict {
            requested: backend.clone(),
            active: active.clone(),
        });
    }
    Ok(())
}

fn install(backend: &Backend) -> Result<(), String> {
    match backend {
        Backend::Tract => {
            ort::set_api(ort_tract::api());
            Ok(())
        }
        #[cfg(feature = "onnxruntime")]
        Backend::OnnxRuntime(lib) => install_onnxruntime(lib),
        #[cfg(not(feature = "onnxruntime"))]
        Backend::OnnxRuntime(_) => Err("not compiled in".into()),
    }
}

/// Installs the API table of the ONNX Runtime library at `path` as `ort`'s. With tract compiled
/// in (`ort`'s `alternative-backend`), `ort` never reads a dynamic library's table itself
/// (`ort::init_from` only loads the library, and the first session then panics), so this does
/// the two steps `ort` would: `OrtGetApiBase`, then `GetApi(ORT_API_VERSION)`.
// `unsafe` here: calling into the C library the user named (the crate's other uses are the
// projection's AVX2 dispatch).
#[cfg(feature = "onnxruntime")]
#[allow(unsafe_code)]
fn install_onnxruntime(path: &Path) -> Result<(), String> {
    use std::ffi::CStr;
    // SAFETY: loading runs the library's initialisers; it is the ONNX Runtime the user chose.
    // (libloading's error names the file.)
    let lib = unsafe { libloading::Library::new(path) }.map_err(|e| e.to_string())?;
    // SAFETY: every ONNX Runtime exports `OrtGetApiBase` with this signature
    // (onnxruntime_c_api.h), returning a pointer to a static table.
    let base = unsafe {
        let get: libloading::Symbol<
            '_,
            unsafe extern "system" fn() -> *const ort::sys::OrtApiBase,
        > = lib
            .get(b"OrtGetApiBase\0")
            .map_err(|e| format!("not an ONNX Runtime library: {e}"))?;
        get()
    };
    if base.is_null() {
        return Err("OrtGetApiBase returned nothing".into());
    }
    // SAFETY: `base` points to the library's static `OrtApiBase`; its version string is null
    // or a static NUL-terminated string, and `GetApi` returns null or a static table at least
    // as long as the version asked for (ONNX Runtime only appends to it).
    let (version, api) = unsafe {
        let text = ((*base).GetVersionString)();
        let version = if text.is_null() {
            "(no version)".to_string()
        } else {
            CStr::from_ptr(text).to_string_lossy().into_owned()
        };
        (version, ((*base).GetApi)(ort::sys::ORT_API_VERSION))
    };
    if api.is_null() {
        return Err(format!(
            "ONNX Runtime {version} does not provide C API version {} (too old?)",
            ort::sys::ORT_API_VERSION
        ));
    }
    // SAFETY: non-null, so it points to the library's static table of the requested version.
    if !ort::set_api(unsafe { (*api).clone() }) {
        return Err("ort already runs on another API table".into());
    }
    // The table's functions live in the library: it stays loaded for the process.
    std::mem::forget(lib);
    Ok(())
}

/// A loaded policy network.
pub struct OnnxPolicy {
    session: Session,
    /// The input tensor, made once: each call writes the window into the engine's own buffer
    /// (tract would otherwise copy a fresh view into a new tensor per call).
    input: Tensor<f32>,
    path: PathBuf,
    backend: Backend,
    heads: Heads,
    /// The engine runs the graph without its reconstruction head.
    pruned: bool,
}

impl std::fmt::Debug for OnnxPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnnxPolicy")
            .field("path", &self.path)
            .field("backend", &self.backend)
            .finish()
    }
}

impl OnnxPolicy {
    /// Loads and checks `path` on `backend`, one intra-op thread (the policy is a single small
    /// network; the harness owns the other core).
    pub fn load(path: &Path, backend: Backend) -> Result<Self, ModelError> {
        let bytes = std::fs::read(path).map_err(|source| ModelError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_bytes(&bytes, path, backend)
    }

    /// Loads and checks an in-memory model for flying ([`Heads::Flight`]); `path` only names
    /// it in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path, backend: Backend) -> Result<Self, ModelError> {
        Self::from_bytes_with(bytes, path, backend, Heads::Flight)
    }

    /// [`Self::from_bytes`] computing `heads`.
    pub fn from_bytes_with(
        bytes: &[u8],
        path: &Path,
        backend: Backend,
        heads: Heads,
    ) -> Result<Self, ModelError> {
        let load_err = |e: &dyn std::fmt::Display| ModelError::Load {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        pin_tract_kernels();
        let mut proto = check_declared(bytes, path)?;
        // Flight: the graph without the reconstruction output (the engines drop the nodes no
        // remaining output needs). Only where decoding and re-encoding the file loses nothing:
        // tract's onnx.proto lacks a few newer fields, and a file using them goes to the engine
        // whole (its head is then computed and not read).
        let flight_bytes =
            (heads == Heads::Flight && prost::Message::encode_to_vec(&proto) == bytes).then(|| {
                if let Some(graph) = proto.graph.as_mut() {
                    graph.output.retain(|o| o.name != OUTPUT_NAMES[2]);
                }
                prost::Message::encode_to_vec(&proto)
            });
        let pruned = flight_bytes.is_some();
        let bytes = flight_bytes.as_deref().unwrap_or(bytes);
        activate(&backend)?;
        let env = ENVIRONMENT
            .get_or_init(|| ort::init().build().map_err(|e| e.to_string()))
            .as_ref()
            .map_err(|e| load_err(e))?;
        let session = Session::builder(env)
            .map_err(|e| load_err(&e))?
            .with_optimization_level(GraphOptimizationLevel::Level3)
            .map_err(|e| load_err(&e))?
            .with_intra_threads(1)
            .map_err(|e| load_err(&e))?
            .commit_from_memory(bytes)
            .map_err(|e| load_err(&e))?;
        check_contract(&session, path, pruned)?;
        let input = Tensor::from_array((INPUT_SHAPE, vec![0.0f32; INPUT_LEN].into_boxed_slice()))
            .map_err(|e| load_err(&e))?;
        Ok(OnnxPolicy {
            session,
            input,
            path: path.to_path_buf(),
            backend,
            heads,
            pruned,
        })
    }

    /// The model file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The backend running it.
    pub fn backend(&self) -> &Backend {
        &self.backend
    }

    /// True when the engine runs the graph without its reconstruction head ([`Heads::Flight`]
    /// on a file that re-encodes losslessly, as every file the trainer writes does).
    pub fn is_pruned(&self) -> bool {
        self.pruned
    }

    /// Runs the network on one input of [`INPUT_LEN`] floats (window-major, then rows, then
    /// columns). Non-finite outputs are returned as they are; the choice rejects them.
    pub fn infer(&mut self, input: &[f32]) -> Result<PolicyOutputs, ModelError> {
        if input.len() != INPUT_LEN {
            return Err(ModelError::InputLength { found: input.len() });
        }
        let infer_err = |e: ort::Error| ModelError::Inference(e.to_string());
        let (_, buffer) = self
            .input
            .try_extract_tensor_mut::<f32>()
            .map_err(infer_err)?;
        buffer.copy_from_slice(input);
        let outputs = self
            .session
            .run(ort::inputs![INPUT_NAME => &self.input])
            .map_err(infer_err)?;
        let get = |i: usize| -> Result<&[f32], ModelError> {
            let (_, data) = outputs[OUTPUT_NAMES[i]]
                .try_extract_tensor::<f32>()
                .map_err(infer_err)?;
            let want: usize = OUTPUT_SHAPES[i].iter().product();
            if data.len() != want {
                return Err(ModelError::Inference(format!(
                    "output `{}` has {} floats, expected {want}",
                    OUTPUT_NAMES[i],
                    data.len()
                )));
            }
            Ok(data)
        };
        let scores = get(0)?;
        let offsets = get(1)?;
        let reconstruction = match self.heads {
            Heads::All => Some(get(2)?.to_vec()),
            Heads::Flight => None,
        };
        Ok(PolicyOutputs {
            scores: std::array::from_fn(|o| scores[o]),
            offsets: std::array::from_fn(|o| [offsets[2 * o], offsets[2 * o + 1]]),
            reconstruction,
        })
    }
}

fn shape_text(dims: &[usize]) -> String {
    let parts: Vec<String> = dims.iter().map(|d| d.to_string()).collect();
    format!("[{}]", parts.join(", "))
}

/// One side (inputs or outputs) of the contract.
struct Side {
    kind: &'static str,
    names: &'static [&'static str],
    shapes: &'static [&'static [usize]],
}

const INPUTS: Side = Side {
    kind: "input",
    names: &[INPUT_NAME],
    shapes: &[&INPUT_SHAPE],
};
const OUTPUTS: Side = Side {
    kind: "output",
    names: &OUTPUT_NAMES,
    shapes: &OUTPUT_SHAPES,
};
/// The outputs a [`Heads::Flight`] session has: the first two.
const FLIGHT_OUTPUTS: Side = Side {
    kind: "output",
    names: OUTPUT_NAMES.split_at(2).0,
    shapes: OUTPUT_SHAPES.split_at(2).0,
};

/// Checks one side's tensors (names, element type, shape; symbolic dimensions accepted).
fn check_side(side: &Side, found: &[TensorInfo], path: &Path) -> Result<(), ModelError> {
    let listed = found
        .iter()
        .map(|t| format!("`{}`", t.name))
        .collect::<Vec<_>>()
        .join(", ");
    let mismatch = |tensor: &str, expected: String, found: String| ModelError::Contract {
        path: path.to_path_buf(),
        kind: side.kind,
        tensor: tensor.to_string(),
        expected,
        found,
    };
    if found.len() != side.names.len() {
        return Err(mismatch(
            "(count)",
            format!("{} tensors ({})", side.names.len(), side.names.join(", ")),
            format!("{} ({listed})", found.len()),
        ));
    }
    for (name, dims) in side.names.iter().zip(side.shapes) {
        let Some(t) = found.iter().find(|t| t.name == *name) else {
            return Err(mismatch(
                name,
                "a tensor of that name".into(),
                format!("only {listed}"),
            ));
        };
        let shape_ok = t.shape.len() == dims.len()
            && t.shape
                .iter()
                .zip(dims.iter())
                .all(|(f, &w)| f.is_none_or(|f| f == w as i64));
        if t.element_type != "FLOAT" || !shape_ok {
            let dims_found: Vec<String> = t
                .shape
                .iter()
                .map(|d| d.map_or("?".into(), |n| n.to_string()))
                .collect();
            return Err(mismatch(
                name,
                format!("FLOAT {}", shape_text(dims)),
                format!("{} [{}]", t.element_type, dims_found.join(", ")),
            ));
        }
    }
    Ok(())
}

/// The x86-64 features tract's kernels are chosen without (see [`pin_tract_kernels`]).
pub const PINNED_TRACT_ISA: &str = "-avx512f,-avx512vnni,-avx512fp16,-avxvnni,-amx-int8,-amx-bf16";

/// Pins tract's matrix kernels to one tier on x86-64 CPUs with AVX2 and FMA, so a policy
/// flies the same on them. tract picks its kernels by the CPU it runs on, and its AVX-512
/// ones sum in another order: the outputs then differ in their last bits, and a flight
/// diverges (`lb` on the T, seed 1, flew 62 paths on a Xeon with AVX-512 and 93 on an EPYC
/// without; with the pin, 93 on both). Within the pinned tier tract still picks a tile by
/// the CPU's vendor; that choice gave the same flights on the Xeon and the EPYC measured, which
/// is all this claims. The pin is tract's `TRACT_CPU_ISA` knob, without [`PINNED_TRACT_ISA`],
/// set before tract first probes the CPU (every model load here calls this first); a
/// `TRACT_CPU_ISA` the user set is left as it is. Idempotent. Nothing to pin off x86-64.
pub fn pin_tract_kernels() {
    #[cfg(target_arch = "x86_64")]
    {
        static PIN: std::sync::Once = std::sync::Once::new();
        PIN.call_once(|| {
            if std::env::var_os("TRACT_CPU_ISA").is_none() {
                tract_onnx::tract_core::knobs::set_str("TRACT_CPU_ISA", PINNED_TRACT_ISA);
            }
        });
    }
}

/// Checks the inputs and outputs the file declares against the contract, before any engine
/// analyses the graph (whose errors would name an inner node rather than the contract).
fn check_declared(bytes: &[u8], path: &Path) -> Result<tract_onnx::pb::ModelProto, ModelError> {
    use tract_onnx::prelude::Framework;
    let load = |message: String| ModelError::Load {
        path: path.to_path_buf(),
        message,
    };
    let proto = tract_onnx::onnx()
        .proto_model_for_read(&mut &bytes[..])
        .map_err(|e| load(format!("{e:#}")))?;
    let graph = proto
        .graph
        .as_ref()
        .ok_or_else(|| load("the file has no graph".into()))?;
    let initializers: std::collections::HashSet<&str> =
        graph.initializer.iter().map(|t| t.name.as_str()).collect();
    let inputs: Vec<TensorInfo> = graph
        .input
        .iter()
        .filter(|v| !initializers.contains(v.name.as_str()))
        .map(tensor_info)
        .collect();
    let outputs: Vec<TensorInfo> = graph.output.iter().map(tensor_info).collect();
    check_side(&INPUTS, &inputs, path)?;
    check_side(&OUTPUTS, &outputs, path)?;
    // Weights that are NaN or infinite: some activations (tract's sigmoid) turn them into
    // finite garbage, so the outputs cannot be trusted to show them. Refuse them here.
    let constants = graph
        .node
        .iter()
        .flat_map(|n| n.attribute.iter().filter_map(|a| a.t.as_ref()));
    for t in graph.initializer.iter().chain(constants) {
        if let Some(at) = first_non_finite(t) {
            return Err(ModelError::Contract {
                path: path.to_path_buf(),
                kind: "weight",
                tensor: t.name.clone(),
                expected: "finite values".into(),
                found: format!("a non-finite value at element {at}"),
            });
        }
    }
    Ok(proto)
}

/// The index of the first NaN or infinite value of a float tensor.
fn first_non_finite(t: &tract_onnx::pb::TensorProto) -> Option<usize> {
    use tract_onnx::pb::tensor_proto::DataType;
    if t.data_type == DataType::Float as i32 {
        if let Some(i) = t.float_data.iter().position(|v| !v.is_finite()) {
            return Some(i);
        }
        t.raw_data
            .chunks_exact(4)
            .position(|c| !f32::from_le_bytes([c[0], c[1], c[2], c[3]]).is_finite())
    } else if t.data_type == DataType::Double as i32 {
        if let Some(i) = t.double_data.iter().position(|v| !v.is_finite()) {
            return Some(i);
        }
        t.raw_data.chunks_exact(8).position(|c| {
            let mut b = [0u8; 8];
            b.copy_from_slice(c);
            !f64::from_le_bytes(b).is_finite()
        })
    } else {
        None
    }
}

/// An engine's view of one input or output, in the declared form's terms.
fn outlet_info(o: &ort::value::Outlet) -> TensorInfo {
    let ty = o.dtype();
    TensorInfo {
        name: o.name().to_string(),
        element_type: match ty.tensor_type() {
            Some(TensorElementType::Float32) => "FLOAT".into(),
            Some(t) => format!("{t:?}"),
            None => format!("{ty:?}"),
        },
        shape: ty
            .tensor_shape()
            .map(|s| s.iter().map(|&d| (d >= 0).then_some(d)).collect())
            .unwrap_or_default(),
    }
}

/// Checks the engine's inputs and outputs against the contract (the flight heads alone for a
/// `pruned` graph).
fn check_contract(session: &Session, path: &Path, pruned: bool) -> Result<(), ModelError> {
    let inputs: Vec<TensorInfo> = session.inputs().iter().map(outlet_info).collect();
    let outputs: Vec<TensorInfo> = session.outputs().iter().map(outlet_info).collect();
    check_side(&INPUTS, &inputs, path)?;
    check_side(
        if pruned { &FLIGHT_OUTPUTS } else { &OUTPUTS },
        &outputs,
        path,
    )
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;

    /// After the pin tract's kernels are chosen from a feature set without AVX-512 (unless
    /// the environment names its own), whatever the CPU has.
    #[test]
    fn tract_kernels_are_pinned_below_avx512() {
        use tract_onnx::tract_core::internal::tract_linalg::isa::{Isa, native};
        pin_tract_kernels();
        if std::env::var_os("TRACT_CPU_ISA").is_none() {
            for isa in [
                Isa::X86_64Avx512f,
                Isa::X86_64Avx512Vnni,
                Isa::X86_64Avx512Fp16,
                Isa::X86_64AvxVnni,
                Isa::X86_64AmxInt8,
                Isa::X86_64AmxBf16,
            ] {
                assert!(!native().has(isa), "{}", isa.name());
            }
        }
    }
}
