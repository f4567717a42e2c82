//! The photos the editor has open: analysed once, kept in memory under random ids, the oldest
//! forgotten first. Ids are drawn at random so one page cannot guess another's photos, and they
//! are only ever map keys, never paths.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

use super::engine::Analysis;
use super::preview::Preview;

/// One open photo: the analysis (full resolution) and its preview textures.
pub struct Entry {
    /// The library's analysis.
    pub analysis: Analysis,
    /// The textures the shader reads.
    pub preview: Preview,
}

/// The open photos.
pub struct Store {
    cap: usize,
    inner: Mutex<Inner>,
}

struct Inner {
    entries: VecDeque<(String, Arc<Entry>)>,
    initial: Option<String>,
}

impl Store {
    /// A store keeping at most `cap` photos.
    pub fn new(cap: usize) -> Store {
        Store {
            cap: cap.max(1),
            inner: Mutex::new(Inner {
                entries: VecDeque::new(),
                initial: None,
            }),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        // A panic in another request must not take the whole editor down: the data behind the
        // lock is a list of immutable entries, always consistent.
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Keeps `entry` under `id`, forgetting the oldest photo when full.
    pub fn insert(&self, id: String, entry: Entry) -> Arc<Entry> {
        let entry = Arc::new(entry);
        let mut g = self.lock();
        while g.entries.len() >= self.cap {
            g.entries.pop_front();
        }
        g.entries.push_back((id, entry.clone()));
        entry
    }

    /// The photo under `id`.
    pub fn get(&self, id: &str) -> Option<Arc<Entry>> {
        self.lock()
            .entries
            .iter()
            .find(|(k, _)| k == id)
            .map(|(_, e)| e.clone())
    }

    /// Marks `id` as the photo given on the command line.
    pub fn set_initial(&self, id: String) {
        self.lock().initial = Some(id);
    }

    /// The id of the photo given on the command line, while it is still open.
    pub fn initial(&self) -> Option<String> {
        let g = self.lock();
        let id = g.initial.clone()?;
        g.entries.iter().any(|(k, _)| *k == id).then_some(id)
    }
}
