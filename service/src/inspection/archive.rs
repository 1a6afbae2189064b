//! The replay archive: production results a task's `[archive]` policy keeps, with the frame
//! they ran on (lossless) and everything that decided them pinned, so that any of them can be
//! run again exactly as it ran (`replay.rs`) or become a golden image.
//!
//! Archiving stays off the inspection path: the inspection hands its frame (shared, not
//! copied) and its answer to a bounded queue and answers at once; one writer thread, at a
//! lower CPU priority than the inspections, encodes the PNG, writes the file and then the
//! record, and evicts the oldest records past the quota. When the queue is full the result is
//! not archived (counted, logged once per burst): the line is never slowed for its archive.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};

use prost::Message;
use rovis_proto::rovis::v1 as pb;

use super::inspect::Prepared;
use crate::cameras::sources::SourceImage;
use crate::error::ServiceError;
use crate::runtime::metrics::ArchiveMetrics;
use crate::store::Store;
use crate::store::archive::{self as stored, ArchivedResult, Pinned};
use crate::store::inspection::StoredTemplate;

/// The niceness of the writer thread: inspections come first.
const WRITER_NICENESS: i32 = 10;

/// What the writer gets for one result.
struct Job {
    record: ArchivedResult,
    document: String,
    templates: Vec<Arc<StoredTemplate>>,
    source: Arc<SourceImage>,
}

#[derive(Debug)]
pub(super) struct Archive {
    /// `None` when archiving is off (`inspection.archive_max_mb = 0`, or no data directory).
    queue: Option<SyncSender<Job>>,
    folder: Option<PathBuf>,
    pub(super) max_bytes: u64,
    metrics: ArchiveMetrics,
    dropped_log: super::history::BurstLog,
}

impl std::fmt::Debug for Job {
    fn fmt(&self, formatter: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        formatter
            .debug_struct("Job")
            .field("result_id", &self.record.result_id)
            .finish_non_exhaustive()
    }
}

/// This rovisd's build: its version and OpenCV's.
pub(super) fn build() -> String {
    format!(
        "rovisd {}; OpenCV {}",
        env!("CARGO_PKG_VERSION"),
        opencv::core::get_version_string().unwrap_or_else(|_| "unknown".into())
    )
}

/// The settings besides the inputs that can change a result: OpenCV's thread count (how a
/// parallel reduction splits) and the CPU features its kernels dispatch on.
pub(super) fn settings() -> String {
    format!(
        "opencv_threads={}; cpu={}",
        opencv::core::get_num_threads().unwrap_or(-1),
        opencv::core::get_cpu_features_line()
            .unwrap_or_default()
            .trim()
    )
}

impl Archive {
    /// Starts the writer, after removing the files a crash left without their record.
    pub(super) fn start(
        store: Arc<Store>,
        max_mb: u64,
        queue: u32,
        metrics: ArchiveMetrics,
    ) -> Result<Self, crate::store::StoreError> {
        let max_bytes = max_mb.saturating_mul(1 << 20);
        let folder = store
            .path()
            .and_then(Path::parent)
            .map(|dir| dir.join(stored::FOLDER));
        let held = store.with(|connection| stored::bytes(connection))?;
        metrics.bytes.set(held as i64);
        let queue = match (&folder, max_bytes) {
            (Some(folder), 1..) => {
                std::fs::create_dir_all(folder).map_err(|source| {
                    crate::store::StoreError::CreateDir {
                        path: folder.clone(),
                        source,
                    }
                })?;
                sweep(&store, folder)?;
                let (sender, receiver) = std::sync::mpsc::sync_channel(queue as usize);
                let writer = Writer {
                    store,
                    folder: folder.clone(),
                    max_bytes,
                    metrics: metrics.clone(),
                };
                std::thread::Builder::new()
                    .name("rovis-archive".into())
                    .spawn(move || writer.run(receiver))
                    .map_err(|error| crate::store::StoreError::Task(error.to_string()))?;
                Some(sender)
            }
            _ => None,
        };
        Ok(Self {
            queue,
            folder,
            max_bytes,
            metrics,
            dropped_log: Default::default(),
        })
    }

    /// Hands a kept production result to the writer when its task's policy keeps it. Cheap:
    /// the frame is shared, the answer's bytes a few kilobytes.
    pub(super) fn offer(
        &self,
        prepared: &Prepared,
        response: &pb::InspectResponse,
        source: &Arc<SourceImage>,
    ) {
        let Some(queue) = &self.queue else { return };
        if response.result_id == 0
            || !prepared
                .task
                .archive
                .keeps(response.result_id, response.passed)
        {
            return;
        }
        let stored = &prepared.stored;
        let templates = stored
            .template_hashes
            .keys()
            .filter_map(|name| prepared.templates.get(name).cloned())
            .collect();
        let job = Job {
            record: ArchivedResult {
                result_id: response.result_id as i64,
                task: stored.name.clone(),
                version: stored.version,
                passed: response.passed,
                inspected_at_ms: crate::store::inspection::now_ms(),
                response: response.encode_to_vec(),
                document_sha256: crate::store::audit::sha256_hex(stored.document.as_bytes()),
                template_hashes: stored.template_hashes.clone(),
                frame_file: format!("{}.png", response.result_id),
                frame_bytes: 0,
                frame_sha256: String::new(),
                width: 0,
                height: 0,
                build: build(),
                settings: settings(),
                archived_at_ms: 0,
                label: response.trigger_label.clone(),
            },
            document: stored.document.clone(),
            templates,
            source: source.clone(),
        };
        match queue.try_send(job) {
            Ok(()) => {}
            Err(TrySendError::Full(job) | TrySendError::Disconnected(job)) => {
                self.metrics.dropped.inc();
                self.dropped_log.log(&format!(
                    "result {} of task '{}' not archived: the archive writer's queue (inspection.archive_queue) is full; raise it, or archive fewer results",
                    job.record.result_id, job.record.task,
                ));
            }
        }
    }

    /// The frame file of a record.
    pub(super) fn frame_path(&self, record: &ArchivedResult) -> Option<PathBuf> {
        self.folder
            .as_ref()
            .map(|folder| folder.join(&record.frame_file))
    }

    /// The folder of the frame files, when archiving is possible.
    pub(super) fn folder(&self) -> Option<&Path> {
        self.folder.as_deref()
    }

    pub(super) fn bytes_changed(&self, held: u64) {
        self.metrics.bytes.set(held as i64);
    }
}

/// Removes the files no record names (a crash between a file and its record).
fn sweep(store: &Store, folder: &Path) -> Result<(), crate::store::StoreError> {
    let files: Vec<String> = std::fs::read_dir(folder)
        .map_err(|source| crate::store::StoreError::CreateDir {
            path: folder.into(),
            source,
        })?
        .filter_map(|entry| entry.ok()?.file_name().into_string().ok())
        .collect();
    let orphans = store.with(|connection| stored::orphans(connection, &files))?;
    if !orphans.is_empty() {
        tracing::warn!(
            files = orphans.len(),
            "archive files without a record (left by a crash) removed"
        );
    }
    remove_files(folder, &orphans);
    Ok(())
}

/// Deletes the files of records already removed from the store.
pub(super) fn remove_files(folder: &Path, files: &[String]) {
    for file in files {
        if let Err(error) = std::fs::remove_file(folder.join(file))
            && error.kind() != std::io::ErrorKind::NotFound
        {
            tracing::warn!(%error, file, "an archive file could not be removed");
        }
    }
}

struct Writer {
    store: Arc<Store>,
    folder: PathBuf,
    max_bytes: u64,
    metrics: ArchiveMetrics,
}

impl Writer {
    fn run(self, jobs: Receiver<Job>) {
        lower_priority();
        let failures = super::history::BurstLog::default();
        // Ends when the Inspection (the sender) is dropped, after the results queued.
        for job in jobs {
            let id = job.record.result_id;
            if let Err(error) = self.write(job) {
                self.metrics.dropped.inc();
                failures.log(&format!("result {id} not archived: {error}"));
            }
        }
    }

    fn write(&self, job: Job) -> Result<(), ServiceError> {
        let image = job.source.mat()?;
        let png = rovis_vision::encoding::encode(image, rovis_vision::encoding::ImageFormat::Png)
            .map_err(|error| {
            ServiceError::vision_failure(error, "encoding an archived frame")
        })?;
        let mut record = job.record;
        record.frame_bytes = png.len() as u64;
        record.frame_sha256 = crate::store::audit::sha256_hex(&png);
        record.width = opencv::prelude::MatTraitConst::cols(image) as u32;
        record.height = opencv::prelude::MatTraitConst::rows(image) as u32;
        record.archived_at_ms = crate::store::inspection::now_ms();
        let path = self.folder.join(&record.frame_file);
        write_durably(&path, &png)
            .map_err(|error| ServiceError::Internal(format!("{}: {error}", path.display())))?;
        let pinned = Pinned {
            document: job.document,
            templates: job
                .templates
                .iter()
                .map(|entry| entry.as_ref().clone())
                .collect(),
        };
        let max_bytes = self.max_bytes;
        let added = self
            .store
            .with(|connection| {
                let added = stored::add(connection, &record, &pinned, max_bytes)?;
                Ok((added, stored::bytes(connection)?))
            })
            .map_err(ServiceError::from_store);
        let (added, held) = match added {
            Ok(added) => added,
            Err(error) => {
                remove_files(&self.folder, std::slice::from_ref(&record.frame_file));
                return Err(error);
            }
        };
        if !added.stored {
            remove_files(&self.folder, std::slice::from_ref(&record.frame_file));
            return Err(ServiceError::Internal(format!(
                "its frame ({} bytes) is larger than the whole archive (inspection.archive_max_mb)",
                record.frame_bytes
            )));
        }
        remove_files(&self.folder, &added.evicted);
        self.metrics.written.inc();
        self.metrics.evicted.inc_by(added.evicted.len() as u64);
        self.metrics.bytes.set(held as i64);
        Ok(())
    }
}

/// Lowers this thread's CPU priority: Linux gives each thread its own niceness, so only the
/// writer yields to the inspections.
#[allow(unsafe_code)]
fn lower_priority() {
    // SAFETY: nice(2) takes a plain integer and changes only the calling thread's priority;
    // its result (the new niceness, or -1 on failure) needs no handling: a writer at the
    // normal priority still works.
    let _ = unsafe { libc::nice(WRITER_NICENESS) };
}

/// Writes a file so that it is complete or absent after a crash: to a temporary name, synced,
/// then renamed.
fn write_durably(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let partial = path.with_extension("part");
    let mut file = std::fs::File::create(&partial)?;
    file.write_all(bytes)?;
    file.sync_all()?;
    std::fs::rename(&partial, path)
}
