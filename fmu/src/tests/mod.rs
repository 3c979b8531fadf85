//! The C entry points called as an importer would, in process.

use std::ffi::{c_char, c_void, CString};
use std::path::Path;
use std::ptr::null_mut;

use protocol::Scenario;

use crate::fmi2::{self, Fmi2CallbackFunctions};
use crate::fmi3::*;

const OK: i32 = 0;
const DISCARD: i32 = 2;
const ERROR: i32 = 3;

fn scenario(name: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name);
    Scenario::load(&path).unwrap()
}

/// A resources folder with the scenario, and its token.
fn resources(s: &Scenario) -> (tempfile::TempDir, CString) {
    let dir = tempfile::tempdir().unwrap();
    let text = s.to_toml_string();
    std::fs::write(dir.path().join("scenario.toml"), &text).unwrap();
    let token = CString::new(plant_model::fmi::description::token(&text)).unwrap();
    (dir, token)
}

unsafe extern "C" fn count_log(env: *mut c_void, _: i32, _: *const c_char, _: *const c_char) {
    // SAFETY: the tests pass a pointer to a live counter.
    unsafe { *(env as *mut u32) += 1 };
}

fn instantiate3(dir: &Path, token: &CString, log_count: &mut u32) -> *mut c_void {
    let path = CString::new(format!("{}/", dir.display())).unwrap();
    // SAFETY: valid strings and a callback with its live environment.
    unsafe {
        fmi3InstantiateCoSimulation(
            c"p".as_ptr(),
            token.as_ptr(),
            path.as_ptr(),
            false,
            false,
            false,
            false,
            log_count as *mut u32 as *mut c_void,
            Some(count_log),
            null_mut(),
        )
    }
}

#[test]
fn fmi3_run_equals_the_native_plant_and_misuse_is_refused() {
    let s = scenario("spatial-300kmh.toml");
    let (dir, token) = resources(&s);
    let mut logs = 0u32;
    // A wrong token or a missing resource gives no instance, and says why.
    let wrong = CString::new("{0}").unwrap();
    assert!(instantiate3(dir.path(), &wrong, &mut logs).is_null());
    assert!(instantiate3(Path::new("/nonexistent"), &token, &mut logs).is_null());
    assert_eq!(logs, 2);
    let i = instantiate3(dir.path(), &token, &mut logs);
    assert!(!i.is_null());
    let u: Vec<f64> = (0..400).map(|k| 100.0 + (k as f64 * 0.02).cos()).collect();
    let native = plant_model::tools::simulate_open_loop(&s, &u).unwrap();
    let h = s.simulation.step;
    let outputs = [2u32, 5];
    let mut y = [0.0; 2];
    // SAFETY: every array holds the count passed with it.
    unsafe {
        assert_eq!(
            fmi3GetFloat64(i, outputs.as_ptr(), 2, y.as_mut_ptr(), 2),
            ERROR
        );
        assert_eq!(
            fmi3EnterInitializationMode(i, false, 0.0, 0.0, false, 0.0),
            OK
        );
        assert_eq!(fmi3ExitInitializationMode(i), OK);
        // Null arrays, count mismatches and other types are refused.
        assert_eq!(
            fmi3GetFloat64(i, std::ptr::null(), 2, y.as_mut_ptr(), 2),
            ERROR
        );
        assert_eq!(
            fmi3GetFloat64(i, outputs.as_ptr(), 2, y.as_mut_ptr(), 1),
            ERROR
        );
        assert_eq!(fmi3GetInt32(i, outputs.as_ptr(), 1, null_mut(), 1), ERROR);
        assert_eq!(fmi3GetInt32(i, std::ptr::null(), 0, null_mut(), 0), OK);
        assert_eq!(fmi3EnterEventMode(i), ERROR);
        assert_eq!(
            fmi3GetFloat64(null_mut(), outputs.as_ptr(), 2, y.as_mut_ptr(), 2),
            ERROR
        );
        let mut state: *mut c_void = null_mut();
        for (k, &uk) in u.iter().enumerate() {
            assert_eq!(
                fmi3GetFloat64(i, outputs.as_ptr(), 2, y.as_mut_ptr(), 2),
                OK
            );
            assert_eq!(y, [native[k].force, native[k].state[0]], "k = {k}");
            assert_eq!(fmi3SetFloat64(i, [1u32].as_ptr(), 1, [uk].as_ptr(), 1), OK);
            if k == 200 {
                assert_eq!(fmi3GetFMUState(i, &mut state), OK);
            }
            let (mut a, mut b, mut c, mut last) = (true, true, true, 0.0);
            let t = k as f64 * h;
            assert_eq!(
                fmi3DoStep(i, t, h, true, &mut a, &mut b, &mut c, &mut last),
                OK
            );
            assert!(!a && !b && !c);
            assert_eq!(last, (k + 1) as f64 * h);
        }
        assert_eq!(
            fmi3DoStep(
                i,
                0.0,
                h,
                true,
                null_mut(),
                null_mut(),
                null_mut(),
                null_mut()
            ),
            ERROR
        );
        assert_eq!(
            fmi3DoStep(
                i,
                400.0 * h,
                3.0 * h,
                true,
                null_mut(),
                null_mut(),
                null_mut(),
                null_mut()
            ),
            DISCARD
        );
        // Serialize the state of step 200 and continue from it in the same instance.
        let mut size = 0;
        assert_eq!(fmi3SerializedFMUStateSize(i, state, &mut size), OK);
        let mut bytes = vec![0u8; size];
        assert_eq!(
            fmi3SerializeFMUState(i, state, bytes.as_mut_ptr(), size - 1),
            ERROR
        );
        assert_eq!(
            fmi3SerializeFMUState(i, state, bytes.as_mut_ptr(), size),
            OK
        );
        let mut back: *mut c_void = null_mut();
        assert_eq!(
            fmi3DeserializeFMUState(i, bytes.as_ptr(), size, &mut back),
            OK
        );
        assert_eq!(
            fmi3DeserializeFMUState(i, bytes.as_ptr(), size - 1, &mut back),
            ERROR
        );
        assert_eq!(fmi3SetFMUState(i, back), OK);
        assert_eq!(
            fmi3GetFloat64(i, outputs.as_ptr(), 2, y.as_mut_ptr(), 2),
            OK
        );
        assert_eq!(y, [native[200].force, native[200].state[0]]);
        assert_eq!(fmi3SetFMUState(i, null_mut()), ERROR);
        assert_eq!(fmi3FreeFMUState(i, &mut state), OK);
        assert_eq!(fmi3FreeFMUState(i, &mut back), OK);
        assert!(state.is_null() && back.is_null());
        assert_eq!(fmi3Terminate(i), OK);
        assert_eq!(fmi3Reset(i), OK);
        assert_eq!(
            fmi3EnterInitializationMode(i, false, 0.0, 0.0, false, 0.0),
            OK
        );
        fmi3FreeInstance(i);
        fmi3FreeInstance(null_mut());
    }
}

#[test]
fn fmi2_instantiates_from_a_file_uri_and_steps() {
    let s = scenario("paper.toml");
    let (dir, token) = resources(&s);
    let uri = CString::new(format!("file://{}", dir.path().display())).unwrap();
    let callbacks = Fmi2CallbackFunctions {
        logger: None,
        allocate_memory: null_mut(),
        free_memory: null_mut(),
        step_finished: null_mut(),
        component_environment: null_mut(),
    };
    // SAFETY: valid strings and callbacks that outlive the instance.
    unsafe {
        let me = fmi2::fmi2Instantiate(
            c"p".as_ptr(),
            0,
            token.as_ptr(),
            uri.as_ptr(),
            &callbacks,
            0,
            0,
        );
        assert!(me.is_null(), "model exchange is not offered");
        let c = fmi2::fmi2Instantiate(
            c"p".as_ptr(),
            1,
            token.as_ptr(),
            uri.as_ptr(),
            &callbacks,
            0,
            0,
        );
        assert!(!c.is_null());
        assert_eq!(fmi2::fmi2SetupExperiment(c, 0, 0.0, 0.0, 1, 1.0), OK);
        assert_eq!(fmi2::fmi2EnterInitializationMode(c), OK);
        assert_eq!(fmi2::fmi2ExitInitializationMode(c), OK);
        let h = s.simulation.step;
        assert_eq!(
            fmi2::fmi2SetReal(c, [1u32].as_ptr(), 1, [150.0].as_ptr()),
            OK
        );
        for k in 0..10 {
            assert_eq!(fmi2::fmi2DoStep(c, k as f64 * h, h, 1), OK);
        }
        let native = plant_model::tools::simulate_open_loop(&s, &[150.0; 10]).unwrap();
        let mut y = [0.0];
        assert_eq!(fmi2::fmi2GetReal(c, [2u32].as_ptr(), 1, y.as_mut_ptr()), OK);
        assert_eq!(y[0], native[10].force);
        let mut t = 0.0;
        assert_eq!(fmi2::fmi2GetRealStatus(c, 2, &mut t), OK);
        assert_eq!(t, 10.0 * h);
        assert_eq!(fmi2::fmi2CancelStep(c), ERROR);
        assert_eq!(fmi2::fmi2Terminate(c), OK);
        fmi2::fmi2FreeInstance(c);
    }
}

#[test]
fn resource_uris_are_decoded() {
    use fmi2::resource_folder;
    assert_eq!(
        resource_folder("file:///tmp/a%20b/"),
        Some("/tmp/a b/".into())
    );
    assert_eq!(resource_folder("file:/tmp/r"), Some("/tmp/r".into()));
    assert_eq!(
        resource_folder("file://localhost/tmp/r"),
        Some("/tmp/r".into())
    );
    assert_eq!(resource_folder("http://x/r"), None);
    assert_eq!(resource_folder("file:///tmp/%2"), None);
}
