//! Recently decoded uploads, by the hash of their bytes. A task editor judges every edit on
//! the same uploaded frame, and decoding a 14 MP JPEG costs a hundred times what the task
//! does; the same bytes sent again are served from here, the pixels shared, not copied. The
//! cache holds at most a budget of decoded bytes, the least recently used going first.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, PoisonError};

use opencv::core::Mat;
use opencv::prelude::*;
use rovis_proto::rovis::v1 as pb;
use sha2::{Digest, Sha256};

/// Decoded bytes the cache may hold: a few 14 MP colour frames.
pub const BUDGET_BYTES: usize = 192 << 20;

/// What identifies an upload: its bytes and how they are to be read.
type Key = [u8; 32];

#[derive(Default)]
pub struct DecodedUploads {
    /// Most recently used last.
    entries: Mutex<VecDeque<(Key, Arc<Mat>)>>,
}

fn key(image: &pb::Image) -> Key {
    let mut hash = Sha256::new();
    for number in [image.encoding, image.width as i32, image.height as i32] {
        hash.update(number.to_le_bytes());
    }
    hash.update(&image.data);
    hash.finalize().into()
}

fn bytes(image: &Mat) -> usize {
    image.total() * image.elem_size().unwrap_or(0)
}

impl std::fmt::Debug for DecodedUploads {
    fn fmt(&self, formatter: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let entries = self.entries.lock().unwrap_or_else(PoisonError::into_inner);
        formatter
            .debug_struct("DecodedUploads")
            .field("entries", &entries.len())
            .finish()
    }
}

impl DecodedUploads {
    /// The decoded image of `image`, decoding it with `decode` (on the caller's thread: the
    /// CPU pool) unless the same bytes were decoded lately.
    pub fn get_or_decode<E>(
        &self,
        image: &pb::Image,
        decode: impl FnOnce() -> Result<Mat, E>,
    ) -> Result<Arc<Mat>, E> {
        let key = key(image);
        {
            let mut entries = self.entries.lock().unwrap_or_else(PoisonError::into_inner);
            if let Some(entry) = entries
                .iter()
                .position(|(cached, _)| *cached == key)
                .and_then(|index| entries.remove(index))
            {
                let decoded = Arc::clone(&entry.1);
                entries.push_back(entry);
                return Ok(decoded);
            }
        }
        let decoded = Arc::new(decode()?);
        let size = bytes(&decoded);
        if size <= BUDGET_BYTES {
            let mut entries = self.entries.lock().unwrap_or_else(PoisonError::into_inner);
            let mut held: usize = entries.iter().map(|(_, image)| bytes(image)).sum();
            while held + size > BUDGET_BYTES {
                let Some((_, oldest)) = entries.pop_front() else {
                    break;
                };
                held -= bytes(&oldest);
            }
            entries.push_back((key, Arc::clone(&decoded)));
        }
        Ok(decoded)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{CV_8UC3, Scalar};

    fn upload(data: &[u8]) -> pb::Image {
        pb::Image {
            encoding: pb::ImageEncoding::Png as i32,
            data: data.to_vec(),
            ..Default::default()
        }
    }

    fn frame(side: i32) -> Mat {
        Mat::new_rows_cols_with_default(side, side, CV_8UC3, Scalar::all(7.0)).unwrap()
    }

    #[test]
    fn the_same_bytes_are_decoded_once_and_the_budget_holds() {
        let cache = DecodedUploads::default();
        let decodes = std::cell::Cell::new(0);
        let decode = |side| {
            decodes.set(decodes.get() + 1);
            Ok::<_, ()>(frame(side))
        };
        let first = cache.get_or_decode(&upload(b"a"), || decode(8)).unwrap();
        let again = cache.get_or_decode(&upload(b"a"), || decode(8)).unwrap();
        assert!(Arc::ptr_eq(&first, &again));
        // Other bytes, or the same bytes read another way, are another image.
        cache.get_or_decode(&upload(b"b"), || decode(8)).unwrap();
        let raw = pb::Image {
            encoding: pb::ImageEncoding::RawBgr8 as i32,
            ..upload(b"a")
        };
        cache.get_or_decode(&raw, || decode(8)).unwrap();
        assert_eq!(decodes.get(), 3);
        // Images that fill the budget push the older ones out; one over it is not kept.
        let side = ((BUDGET_BYTES / 3 / 2) as f64).sqrt() as i32;
        for name in [b"c", b"d", b"e"] {
            cache.get_or_decode(&upload(name), || decode(side)).unwrap();
        }
        let held: usize = cache
            .entries
            .lock()
            .unwrap()
            .iter()
            .map(|(_, image)| bytes(image))
            .sum();
        assert!(held <= BUDGET_BYTES, "{held}");
        cache.get_or_decode(&upload(b"a"), || decode(8)).unwrap();
        assert_eq!(decodes.get(), 7, "the first image was pushed out");
        let huge = ((BUDGET_BYTES / 3) as f64).sqrt() as i32 + 1;
        cache.get_or_decode(&upload(b"f"), || decode(huge)).unwrap();
        cache.get_or_decode(&upload(b"f"), || decode(huge)).unwrap();
        assert_eq!(decodes.get(), 9);
    }
}
