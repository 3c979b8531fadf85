//! Any co-simulation FMU (FMI 3.0 or 2.0) as an [`FmiUnit`]: unpacked to a temporary folder,
//! its shared library loaded with `libloading`, its Float64 (FMI 2.0: Real) variables mapped by
//! name from modelDescription.xml. The FMU keeps its own start values.
//!
//! The C types are written by hand (the FMI headers' few signatures used here): the `fmi-sys`
//! crate generates them with bindgen, which needs libclang at build time.

use std::ffi::{c_char, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use libloading::Library;

use super::{FmiUnit, Status};
use crate::PlantError;

type Instance = *mut c_void;

// FMI 3.0 (fmi3FunctionTypes.h).
type Fmi3Log = extern "C" fn(*mut c_void, i32, *const c_char, *const c_char);
type Fmi3Instantiate = unsafe extern "C" fn(
    *const c_char,
    *const c_char,
    *const c_char,
    bool,
    bool,
    bool,
    bool,
    *mut c_void,
    Option<Fmi3Log>,
    *mut c_void,
) -> Instance;
type Fmi3EnterInit = unsafe extern "C" fn(Instance, bool, f64, f64, bool, f64) -> i32;
type Fmi3DoStep = unsafe extern "C" fn(
    Instance,
    f64,
    f64,
    bool,
    *mut bool,
    *mut bool,
    *mut bool,
    *mut f64,
) -> i32;

// FMI 2.0 (fmi2FunctionTypes.h): the logger is variadic in C; this one reads only the fixed
// arguments (x86-64 System V passes them the same way), so it prints the unformatted message.
type Fmi2Log = extern "C" fn(*mut c_void, *const c_char, i32, *const c_char, *const c_char);
#[repr(C)]
struct Fmi2Callbacks {
    logger: Fmi2Log,
    allocate: unsafe extern "C" fn(usize, usize) -> *mut c_void,
    free: unsafe extern "C" fn(*mut c_void),
    step_finished: *mut c_void,
    environment: *mut c_void,
}
type Fmi2Instantiate = unsafe extern "C" fn(
    *const c_char,
    i32,
    *const c_char,
    *const c_char,
    *const Fmi2Callbacks,
    i32,
    i32,
) -> Instance;
type Fmi2Setup = unsafe extern "C" fn(Instance, i32, f64, f64, i32, f64) -> i32;
type Fmi2DoStep = unsafe extern "C" fn(Instance, f64, f64, i32) -> i32;

// Shared shapes.
type Call = unsafe extern "C" fn(Instance) -> i32;
type Free = unsafe extern "C" fn(Instance);
type SetF64 = unsafe extern "C" fn(Instance, *const u32, usize, *const f64, usize) -> i32;
type GetF64 = unsafe extern "C" fn(Instance, *const u32, usize, *mut f64, usize) -> i32;
type Fmi2SetReal = unsafe extern "C" fn(Instance, *const u32, usize, *const f64) -> i32;
type Fmi2GetReal = unsafe extern "C" fn(Instance, *const u32, usize, *mut f64) -> i32;

extern "C" {
    fn calloc(n: usize, size: usize) -> *mut c_void;
    fn free(p: *mut c_void);
}

extern "C" fn log3(
    _env: *mut c_void,
    status: i32,
    category: *const c_char,
    message: *const c_char,
) {
    log(status, category, message);
}

extern "C" fn log2(
    _env: *mut c_void,
    _name: *const c_char,
    status: i32,
    category: *const c_char,
    message: *const c_char,
) {
    log(status, category, message);
}

fn log(status: i32, category: *const c_char, message: *const c_char) {
    let text = |p: *const c_char| {
        if p.is_null() {
            String::new()
        } else {
            // SAFETY: the FMU passes NUL-terminated strings (checked for null above).
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    };
    eprintln!(
        "plant: FMU [{}] {}: {}",
        Status::from_code(status),
        text(category),
        text(message)
    );
}

#[derive(Clone, Copy)]
enum Api {
    Fmi3 {
        enter_init: Fmi3EnterInit,
        set: SetF64,
        get: GetF64,
        do_step: Fmi3DoStep,
    },
    Fmi2 {
        setup: Fmi2Setup,
        enter_init: Call,
        set: Fmi2SetReal,
        get: Fmi2GetReal,
        do_step: Fmi2DoStep,
    },
}

/// A loaded, instantiated co-simulation FMU.
pub struct ExternalFmu {
    path: PathBuf,
    api: Api,
    exit_init: Call,
    terminate: Call,
    reset: Call,
    free_instance: Free,
    instance: Instance,
    variables: Vec<(String, u32)>,
    // Keeps the FMI 2.0 callbacks at a fixed address for the instance's lifetime.
    _callbacks: Box<Fmi2Callbacks>,
    // Dropped after the instance is freed (fields drop in order, after `Drop::drop`).
    _library: Library,
    dir: PathBuf,
}

// SAFETY: the instance is only ever used through `&mut self`, one call at a time; FMI allows an
// instance to move between threads as long as calls are not concurrent.
unsafe impl Send for ExternalFmu {}

impl Drop for ExternalFmu {
    fn drop(&mut self) {
        // SAFETY: `instance` came from this library's instantiate and is freed exactly once.
        unsafe { (self.free_instance)(self.instance) };
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// What modelDescription.xml says that loading needs.
struct Description {
    version: u8,
    identifier: String,
    token: String,
    variables: Vec<(String, u32)>,
}

fn parse_description(path: &Path, xml: &str) -> Result<Description, PlantError> {
    let bad = |message: String| PlantError::NotAnFmu {
        path: path.to_path_buf(),
        message,
    };
    let doc =
        roxmltree::Document::parse(xml).map_err(|e| bad(format!("modelDescription.xml: {e}")))?;
    let root = doc.root_element();
    let version = match root.attribute("fmiVersion") {
        Some(v) if v.starts_with("3.") => 3,
        Some("2.0") => 2,
        other => {
            return Err(bad(format!(
                "fmiVersion {other:?}: allowed are 2.0 and 3.x"
            )))
        }
    };
    let cs = root
        .children()
        .find(|n| n.has_tag_name("CoSimulation"))
        .ok_or_else(|| bad("not a co-simulation FMU (no <CoSimulation>)".into()))?;
    let identifier = cs
        .attribute("modelIdentifier")
        .ok_or_else(|| bad("<CoSimulation> has no modelIdentifier".into()))?
        .to_string();
    let token_key = if version == 3 {
        "instantiationToken"
    } else {
        "guid"
    };
    let token = root
        .attribute(token_key)
        .ok_or_else(|| bad(format!("no {token_key}")))?
        .to_string();
    let variables_node = root
        .children()
        .find(|n| n.has_tag_name("ModelVariables"))
        .ok_or_else(|| bad("no <ModelVariables>".into()))?;
    let mut variables = Vec::new();
    for v in variables_node.children().filter(|n| n.is_element()) {
        let is_float = if version == 3 {
            v.has_tag_name("Float64")
        } else {
            v.has_tag_name("ScalarVariable") && v.children().any(|c| c.has_tag_name("Real"))
        };
        if !is_float {
            continue;
        }
        let (Some(name), Some(vr)) = (v.attribute("name"), v.attribute("valueReference")) else {
            return Err(bad("a variable without name or valueReference".into()));
        };
        let vr = vr
            .parse()
            .map_err(|_| bad(format!("variable {name}: valueReference {vr:?}")))?;
        variables.push((name.to_string(), vr));
    }
    Ok(Description {
        version,
        identifier,
        token,
        variables,
    })
}

/// Unpacks an FMU into a fresh temporary folder.
fn unpack(path: &Path) -> Result<PathBuf, PlantError> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let dir = std::env::temp_dir().join(format!(
        "pac-fmu-{}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    let file = std::fs::File::open(path).map_err(|source| PlantError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let result = zip::ZipArchive::new(file).and_then(|mut zip| zip.extract(&dir));
    if let Err(e) = result {
        let _ = std::fs::remove_dir_all(&dir);
        return Err(PlantError::NotAnFmu {
            path: path.to_path_buf(),
            message: format!("cannot unpack: {e}"),
        });
    }
    Ok(dir)
}

fn c_string(path: &Path, text: String) -> Result<CString, PlantError> {
    CString::new(text).map_err(|_| PlantError::NotAnFmu {
        path: path.to_path_buf(),
        message: "a path or name contains a NUL byte".into(),
    })
}

/// Looks up one function of the FMU's library.
///
/// # Safety
/// `T` must be the function's C signature.
unsafe fn symbol<T: Copy>(lib: &Library, path: &Path, name: &str) -> Result<T, PlantError> {
    // SAFETY: the caller gives the signature; the pointer is copied out while `lib` lives
    // (ExternalFmu keeps it until the instance is freed).
    unsafe { lib.get::<T>(name.as_bytes()) }
        .map(|s| *s)
        .map_err(|e| PlantError::NotAnFmu {
            path: path.to_path_buf(),
            message: format!("the library lacks {name}: {e}"),
        })
}

impl ExternalFmu {
    /// Unpacks, loads and instantiates a co-simulation FMU.
    pub fn load(path: &Path) -> Result<ExternalFmu, PlantError> {
        let dir = unpack(path)?;
        let loaded = ExternalFmu::load_from(path, &dir);
        if loaded.is_err() {
            let _ = std::fs::remove_dir_all(&dir);
        }
        loaded
    }

    fn load_from(path: &Path, dir: &Path) -> Result<ExternalFmu, PlantError> {
        let xml_path = dir.join("modelDescription.xml");
        let xml = std::fs::read_to_string(&xml_path).map_err(|source| PlantError::Read {
            path: xml_path,
            source,
        })?;
        let d = parse_description(path, &xml)?;
        let platform = if d.version == 3 {
            "x86_64-linux"
        } else {
            "linux64"
        };
        let so = dir
            .join("binaries")
            .join(platform)
            .join(format!("{}.so", d.identifier));
        // SAFETY: loading runs the library's initialisers: the FMU is trusted as the user's
        // choice of plant, like any executable they start.
        let library = unsafe { Library::new(&so) }.map_err(|e| PlantError::NotAnFmu {
            path: path.to_path_buf(),
            message: format!("cannot load {}: {e}", so.display()),
        })?;
        let name = c_string(path, "plant".into())?;
        let token = c_string(path, d.token.clone())?;
        let resources = dir.join("resources");
        let callbacks = Box::new(Fmi2Callbacks {
            logger: log2,
            allocate: calloc,
            free,
            step_finished: std::ptr::null_mut(),
            environment: std::ptr::null_mut(),
        });
        let lib = &library;
        let prefix = if d.version == 3 { "fmi3" } else { "fmi2" };
        // SAFETY (all symbol look-ups and calls below): the signatures are those of the FMI
        // headers for the FMU's version; arguments are valid C strings and pointers that
        // outlive the calls (the callbacks box outlives the instance). Every function is looked
        // up before instantiating, so no failure leaves an instance behind.
        let (exit_init, terminate, reset, free_instance) = unsafe {
            (
                symbol::<Call>(lib, path, &format!("{prefix}ExitInitializationMode"))?,
                symbol::<Call>(lib, path, &format!("{prefix}Terminate"))?,
                symbol::<Call>(lib, path, &format!("{prefix}Reset"))?,
                symbol::<Free>(lib, path, &format!("{prefix}FreeInstance"))?,
            )
        };
        let (api, instance) = unsafe {
            if d.version == 3 {
                let instantiate: Fmi3Instantiate =
                    symbol(lib, path, "fmi3InstantiateCoSimulation")?;
                let api = Api::Fmi3 {
                    enter_init: symbol(lib, path, "fmi3EnterInitializationMode")?,
                    set: symbol(lib, path, "fmi3SetFloat64")?,
                    get: symbol(lib, path, "fmi3GetFloat64")?,
                    do_step: symbol(lib, path, "fmi3DoStep")?,
                };
                let resource_path = c_string(path, format!("{}/", resources.display()))?;
                let instance = instantiate(
                    name.as_ptr(),
                    token.as_ptr(),
                    resource_path.as_ptr(),
                    false,
                    false,
                    false,
                    false,
                    std::ptr::null_mut(),
                    Some(log3),
                    std::ptr::null_mut(),
                );
                (api, instance)
            } else {
                let instantiate: Fmi2Instantiate = symbol(lib, path, "fmi2Instantiate")?;
                let api = Api::Fmi2 {
                    setup: symbol(lib, path, "fmi2SetupExperiment")?,
                    enter_init: symbol(lib, path, "fmi2EnterInitializationMode")?,
                    set: symbol(lib, path, "fmi2SetReal")?,
                    get: symbol(lib, path, "fmi2GetReal")?,
                    do_step: symbol(lib, path, "fmi2DoStep")?,
                };
                let uri = c_string(path, format!("file://{}", resources.display()))?;
                let instance = instantiate(
                    name.as_ptr(),
                    1, // fmi2CoSimulation
                    token.as_ptr(),
                    uri.as_ptr(),
                    &*callbacks,
                    0,
                    0,
                );
                (api, instance)
            }
        };
        if instance.is_null() {
            return Err(PlantError::NotAnFmu {
                path: path.to_path_buf(),
                message: "instantiation failed (the FMU returned no instance)".into(),
            });
        }
        Ok(ExternalFmu {
            path: path.to_path_buf(),
            api,
            exit_init,
            terminate,
            reset,
            free_instance,
            instance,
            variables: d.variables,
            _callbacks: callbacks,
            _library: library,
            dir: dir.to_path_buf(),
        })
    }

    fn check(&self, function: &'static str, code: i32) -> Result<(), PlantError> {
        match Status::from_code(code) {
            Status::Ok | Status::Warning => Ok(()),
            status => Err(PlantError::Fmu {
                path: self.path.clone(),
                function,
                status,
            }),
        }
    }
}

impl FmiUnit for ExternalFmu {
    fn enter_initialization_mode(
        &mut self,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), PlantError> {
        let (has_stop, stop) = (stop_time.is_some(), stop_time.unwrap_or(0.0));
        // SAFETY: a live instance of this library (see `load_from`).
        unsafe {
            match self.api {
                Api::Fmi3 { enter_init, .. } => self.check(
                    "fmi3EnterInitializationMode",
                    enter_init(self.instance, false, 0.0, start_time, has_stop, stop),
                ),
                Api::Fmi2 {
                    setup, enter_init, ..
                } => {
                    let code = setup(self.instance, 0, 0.0, start_time, i32::from(has_stop), stop);
                    self.check("fmi2SetupExperiment", code)?;
                    self.check("fmi2EnterInitializationMode", enter_init(self.instance))
                }
            }
        }
    }

    fn exit_initialization_mode(&mut self) -> Result<(), PlantError> {
        // SAFETY: a live instance of this library.
        let code = unsafe { (self.exit_init)(self.instance) };
        self.check("ExitInitializationMode", code)
    }

    fn set_float64(&mut self, references: &[u32], values: &[f64]) -> Result<(), PlantError> {
        if references.len() != values.len() {
            return Err(PlantError::Lengths {
                call: "set_float64",
                references: references.len(),
                values: values.len(),
            });
        }
        let n = references.len();
        // SAFETY: both slices hold n elements and outlive the call.
        unsafe {
            match self.api {
                Api::Fmi3 { set, .. } => self.check(
                    "fmi3SetFloat64",
                    set(self.instance, references.as_ptr(), n, values.as_ptr(), n),
                ),
                Api::Fmi2 { set, .. } => self.check(
                    "fmi2SetReal",
                    set(self.instance, references.as_ptr(), n, values.as_ptr()),
                ),
            }
        }
    }

    fn get_float64(&mut self, references: &[u32], values: &mut [f64]) -> Result<(), PlantError> {
        if references.len() != values.len() {
            return Err(PlantError::Lengths {
                call: "get_float64",
                references: references.len(),
                values: values.len(),
            });
        }
        let n = references.len();
        // SAFETY: both slices hold n elements and outlive the call.
        unsafe {
            match self.api {
                Api::Fmi3 { get, .. } => self.check(
                    "fmi3GetFloat64",
                    get(
                        self.instance,
                        references.as_ptr(),
                        n,
                        values.as_mut_ptr(),
                        n,
                    ),
                ),
                Api::Fmi2 { get, .. } => self.check(
                    "fmi2GetReal",
                    get(self.instance, references.as_ptr(), n, values.as_mut_ptr()),
                ),
            }
        }
    }

    fn do_step(&mut self, t: f64, h: f64) -> Result<(), PlantError> {
        // SAFETY: a live instance; the out-pointers are locals that outlive the call.
        unsafe {
            match self.api {
                Api::Fmi3 { do_step, .. } => {
                    let (mut event, mut terminate, mut early) = (false, false, false);
                    let mut last = 0.0;
                    let code = do_step(
                        self.instance,
                        t,
                        h,
                        true,
                        &mut event,
                        &mut terminate,
                        &mut early,
                        &mut last,
                    );
                    self.check("fmi3DoStep", code)
                }
                Api::Fmi2 { do_step, .. } => {
                    self.check("fmi2DoStep", do_step(self.instance, t, h, 1))
                }
            }
        }
    }

    fn terminate(&mut self) -> Result<(), PlantError> {
        // SAFETY: a live instance of this library.
        let code = unsafe { (self.terminate)(self.instance) };
        self.check("Terminate", code)
    }

    fn reset(&mut self) -> Result<(), PlantError> {
        // SAFETY: a live instance of this library.
        let code = unsafe { (self.reset)(self.instance) };
        self.check("Reset", code)
    }

    fn reference(&self, name: &str) -> Option<u32> {
        self.variables
            .iter()
            .find(|(n, _)| n == name)
            .map(|&(_, vr)| vr)
    }
}

#[cfg(test)]
#[path = "tests/external.rs"]
mod tests;
