//! Worlds from scene files: the same TOML scenes the `tsubu` CLI runs (`docs/SCENES.md`).
// Exported functions state their pointer contracts in plain words in each comment (as api.rs).
#![allow(clippy::missing_safety_doc)]

use crate::api::{into_handle, tsubu_world};
use crate::result::tsubu_result;
use crate::util::*;
use core::ffi::c_char;

fn scene_world(text: &str, file: &str, steps: *mut u64) -> R<tsubu_core::World> {
    let scene = tsubu::scene::Scene::parse(text, file, "scene")
        .map_err(|e| Fail::new(tsubu_result::Scene, e.to_string()))?;
    let world = scene
        .build()
        .map_err(|e| Fail::new(tsubu_result::Scene, e.to_string()))?;
    if !steps.is_null() {
        out_ptr(steps, "out_steps")?;
        // SAFETY: checked non-NULL and aligned; writable by the caller's contract.
        unsafe { write(steps, scene.steps) };
    }
    Ok(world)
}

/// Create a world from a scene file's text (TOML, UTF-8, `len` bytes; it need not be
/// NUL-terminated), with the materials, walls and inserted particles it describes. The scene's
/// step count is written to `out_steps` unless it is NULL. Output settings of the scene are
/// ignored: the caller steps the world itself.
///
/// Errors: `TSUBU_RESULT_NULL_ARGUMENT`, `TSUBU_RESULT_INVALID_ARGUMENT` (not UTF-8),
/// `TSUBU_RESULT_SCENE` (the detail in `tsubu_last_error` names the key, the line and what is
/// valid). `*out_world` is written only on success.
///
/// Thread safety: may be called from any thread; it touches no existing world.
#[no_mangle]
pub unsafe extern "C" fn tsubu_world_from_scene_toml(
    toml: *const c_char,
    len: usize,
    out_steps: *mut u64,
    out_world: *mut *mut tsubu_world,
) -> tsubu_result {
    guard(|| {
        let out = out_ptr(out_world, "out_world")?;
        // SAFETY: checked by in_array (non-NULL unless len is 0, size in range).
        let bytes = unsafe { in_array(toml.cast::<u8>(), len, "toml") }?;
        let text = core::str::from_utf8(bytes)
            .map_err(|e| invalid(format!("scene text is not UTF-8: {e}")))?;
        let world = scene_world(text, "<string>", out_steps)?;
        unsafe { write(out, into_handle(world)) };
        Ok(())
    })
}

/// Create a world from a scene file (path: NUL-terminated, UTF-8). As
/// `tsubu_world_from_scene_toml`, plus `TSUBU_RESULT_IO` when the file cannot be read.
///
/// Thread safety: may be called from any thread; it touches no existing world.
#[no_mangle]
pub unsafe extern "C" fn tsubu_world_from_scene_file(
    path: *const c_char,
    out_steps: *mut u64,
    out_world: *mut *mut tsubu_world,
) -> tsubu_result {
    guard(|| {
        let out = out_ptr(out_world, "out_world")?;
        if path.is_null() {
            return Err(null("path"));
        }
        // SAFETY: non-NULL and NUL-terminated by the caller's contract.
        let p = unsafe { core::ffi::CStr::from_ptr(path) };
        let p = p
            .to_str()
            .map_err(|e| invalid(format!("path is not UTF-8: {e}")))?;
        let text = std::fs::read_to_string(p)
            .map_err(|e| Fail::new(tsubu_result::Io, format!("cannot read scene file {p}: {e}")))?;
        let world = scene_world(&text, p, out_steps)?;
        unsafe { write(out, into_handle(world)) };
        Ok(())
    })
}
