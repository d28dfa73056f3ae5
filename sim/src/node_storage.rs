//! The simulated rig's non-volatile memory: a node's two storage pages in
//! one file, page A at offset 0 and page B after it, written in place like
//! a flash page.

use std::fs::OpenOptions;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use pamrig_node_fw::storage::{PAGE_LEN, Page, Storage};
use pamrig_protocol::NodeId;

/// Two pages of one node in a file; a missing file reads as blank pages.
#[derive(Clone, Debug)]
pub struct FileStorage {
    path: PathBuf,
}

impl FileStorage {
    /// The storage of `node` in directory `dir` (`node<N>.nvm`).
    pub fn in_dir(dir: &Path, node: NodeId) -> Self {
        Self {
            path: dir.join(format!("node{node}.nvm")),
        }
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn offset(page: Page) -> u64 {
        match page {
            Page::A => 0,
            Page::B => PAGE_LEN as u64,
        }
    }
}

impl Storage for FileStorage {
    type Error = std::io::Error;

    fn read_page(&mut self, page: Page, out: &mut [u8; PAGE_LEN]) -> Result<(), Self::Error> {
        out.fill(0xFF);
        let mut file = match std::fs::File::open(&self.path) {
            Ok(f) => f,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
            Err(e) => return Err(e),
        };
        file.seek(SeekFrom::Start(Self::offset(page)))?;
        let mut read = 0;
        while read < PAGE_LEN {
            let n = file.read(&mut out[read..])?;
            if n == 0 {
                break;
            }
            read += n;
        }
        Ok(())
    }

    fn write_page(&mut self, page: Page, data: &[u8; PAGE_LEN]) -> Result<(), Self::Error> {
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&self.path)?;
        if file.metadata()?.len() < 2 * PAGE_LEN as u64 {
            file.set_len(2 * PAGE_LEN as u64)?;
            // A new file's pages are blank, as erased flash.
            file.seek(SeekFrom::Start(0))?;
            file.write_all(&[0xFF; 2 * PAGE_LEN])?;
        }
        file.seek(SeekFrom::Start(Self::offset(page)))?;
        file.write_all(data)?;
        file.sync_data()
    }
}
