//! An owned MuJoCo virtual file system holding in-memory files for `mj_loadXML`.

use std::alloc::{alloc_zeroed, handle_alloc_error, Layout};
use std::ffi::CString;

use mujoco_sys::{mjMAXVFSNAME, mjVFS};

use crate::MjError;

/// A heap-allocated `mjVFS` (about 2 MB, too big for the stack); its files are freed on drop.
pub(crate) struct Vfs {
    raw: Box<mjVFS>,
}

impl Vfs {
    pub(crate) fn new() -> Vfs {
        let layout = Layout::new::<mjVFS>();
        // SAFETY: the layout has non-zero size. All-zero bytes are a valid mjVFS (integers,
        // chars and null pointers), so the zeroed allocation is an initialised value; it was
        // made with the global allocator and the layout of mjVFS, as Box::from_raw requires.
        let mut raw = unsafe {
            let ptr = alloc_zeroed(layout).cast::<mjVFS>();
            if ptr.is_null() {
                handle_alloc_error(layout);
            }
            Box::from_raw(ptr)
        };
        // SAFETY: `raw` is a valid, exclusively owned mjVFS.
        unsafe { mujoco_sys::mj_defaultVFS(&mut *raw) };
        Vfs { raw }
    }

    /// Adds a file named `name` with the given contents.
    pub(crate) fn add(&mut self, name: &str, contents: &[u8]) -> Result<(), MjError> {
        if name.len() >= mjMAXVFSNAME as usize {
            return Err(MjError::Vfs(format!("file name too long: {name:?}")));
        }
        if contents.is_empty() {
            return Err(MjError::Vfs(format!("file {name:?} is empty")));
        }
        let size = i32::try_from(contents.len())
            .map_err(|_| MjError::Vfs(format!("file {name:?} is larger than 2 GiB")))?;
        let c_name = CString::new(name).map_err(|_| MjError::InteriorNul {
            what: "file name",
            value: name.to_owned(),
        })?;
        // SAFETY: `raw` is a valid mjVFS and `c_name` a NUL-terminated string; MuJoCo copies
        // the name and allocates `size` bytes for the data.
        let status =
            unsafe { mujoco_sys::mj_makeEmptyFileVFS(&mut *self.raw, c_name.as_ptr(), size) };
        match status {
            0 => {}
            1 => return Err(MjError::Vfs("the virtual file system is full".into())),
            2 => return Err(MjError::Vfs(format!("file {name:?} added twice"))),
            other => {
                return Err(MjError::Vfs(format!(
                    "mj_makeEmptyFileVFS returned {other}"
                )))
            }
        }
        // SAFETY: as above; the file was just added, so it is found.
        let index = unsafe { mujoco_sys::mj_findFileVFS(&*self.raw, c_name.as_ptr()) };
        let index = usize::try_from(index)
            .map_err(|_| MjError::Vfs(format!("file {name:?} not found after adding it")))?;
        let data = self.raw.filedata[index].cast::<u8>();
        if data.is_null() || self.raw.filesize[index] != size {
            return Err(MjError::Vfs(format!("no buffer for file {name:?}")));
        }
        // SAFETY: MuJoCo allocated `size` bytes at `data` for this file, which do not overlap
        // `contents` (a Rust slice).
        unsafe { std::ptr::copy_nonoverlapping(contents.as_ptr(), data, contents.len()) };
        Ok(())
    }

    pub(crate) fn as_ptr(&self) -> *const mjVFS {
        &*self.raw
    }
}

impl Drop for Vfs {
    fn drop(&mut self) {
        // SAFETY: `raw` is a valid mjVFS whose file buffers were allocated by MuJoCo;
        // mj_deleteVFS frees them (the mjVFS itself is freed by the Box).
        unsafe { mujoco_sys::mj_deleteVFS(&mut *self.raw) };
    }
}
