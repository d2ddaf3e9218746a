//! C ABI of tsubu. The foundation only reserves this crate (staticlib + cdylib); the C ABI issue
//! fills it (opaque world handle, result codes, bulk views, cbindgen header in `include/`).

/// Version of the library as a NUL-terminated static C string (never freed by the caller).
#[no_mangle]
pub extern "C" fn tsubu_version() -> *const core::ffi::c_char {
    static V: &str = concat!(env!("CARGO_PKG_VERSION"), "\0");
    V.as_ptr().cast()
}

#[cfg(test)]
mod tests {
    #[test]
    fn version_matches_the_core() {
        let s = unsafe { core::ffi::CStr::from_ptr(super::tsubu_version()) };
        assert_eq!(s.to_str().unwrap(), tsubu_core::VERSION);
    }
}
