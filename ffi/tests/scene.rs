//! Worlds from scene files through the C ABI: the same world (same state hash after N steps) as
//! the `tsubu` library builds from the same file, and scene/I-O errors with their detail.
#![allow(clippy::missing_safety_doc)]

use core::ptr::null_mut;
use std::ffi::CString;
use tsubu_ffi::*;

fn last_error() -> String {
    let mut buf = vec![0 as core::ffi::c_char; 4096];
    assert_eq!(
        unsafe { tsubu_last_error(buf.as_mut_ptr(), buf.len()) },
        tsubu_result::Ok
    );
    unsafe { core::ffi::CStr::from_ptr(buf.as_ptr()) }
        .to_string_lossy()
        .into_owned()
}

fn scene_path() -> String {
    format!("{}/../scenes/small_box.toml", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn scene_file_and_text_give_the_rust_world() {
    let path = scene_path();
    let scene = tsubu::scene::Scene::load(&path).unwrap();
    let mut rust = scene.build().unwrap();
    rust.run(200).unwrap();

    let cpath = CString::new(path.clone()).unwrap();
    let mut w = null_mut();
    let mut steps = 0u64;
    assert_eq!(
        unsafe { tsubu_world_from_scene_file(cpath.as_ptr(), &mut steps, &mut w) },
        tsubu_result::Ok
    );
    assert_eq!(steps, scene.steps);
    assert_eq!(unsafe { tsubu_world_step(w, 200) }, tsubu_result::Ok);
    let mut h = 0u64;
    assert_eq!(
        unsafe { tsubu_world_state_hash(w, &mut h) },
        tsubu_result::Ok
    );
    assert_eq!(h, rust.state_hash(), "file");
    unsafe { tsubu_world_free(w) };

    let text = std::fs::read_to_string(&path).unwrap();
    let mut w = null_mut();
    assert_eq!(
        unsafe {
            tsubu_world_from_scene_toml(text.as_ptr().cast(), text.len(), null_mut(), &mut w)
        },
        tsubu_result::Ok
    );
    assert_eq!(unsafe { tsubu_world_step(w, 200) }, tsubu_result::Ok);
    let mut h2 = 0u64;
    assert_eq!(
        unsafe { tsubu_world_state_hash(w, &mut h2) },
        tsubu_result::Ok
    );
    assert_eq!(h2, h, "text");
    unsafe { tsubu_world_free(w) };
}

#[test]
fn scene_errors_name_the_key_and_line_and_io_errors_the_path() {
    let text = "name = \"x\"\n[simulation]\ndt = 1e-5\nsteps = 10\nbogus_key = 3\n";
    let mut w = null_mut();
    let r = unsafe {
        tsubu_world_from_scene_toml(text.as_ptr().cast(), text.len(), null_mut(), &mut w)
    };
    assert_eq!(r, tsubu_result::Scene);
    assert!(w.is_null());
    let e = last_error();
    assert!(e.contains("bogus_key") && e.contains("line"), "{e}");

    let bad = [0xffu8, 0xfe, 0x00];
    let r =
        unsafe { tsubu_world_from_scene_toml(bad.as_ptr().cast(), bad.len(), null_mut(), &mut w) };
    assert_eq!(r, tsubu_result::InvalidArgument);

    let missing = CString::new("/nonexistent/scene.toml").unwrap();
    let r = unsafe { tsubu_world_from_scene_file(missing.as_ptr(), null_mut(), &mut w) };
    assert_eq!(r, tsubu_result::Io);
    assert!(last_error().contains("/nonexistent/scene.toml"));

    assert_eq!(
        unsafe { tsubu_world_from_scene_file(core::ptr::null(), null_mut(), &mut w) },
        tsubu_result::NullArgument
    );
    assert_eq!(
        unsafe {
            tsubu_world_from_scene_toml(text.as_ptr().cast(), text.len(), null_mut(), null_mut())
        },
        tsubu_result::NullArgument
    );
    assert!(w.is_null());
}
