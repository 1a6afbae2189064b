//! The codec of every generated service and client: prost's, with requests checked on the
//! wire before prost builds them. A request that carries no images may be at most
//! [`SMALL_REQUEST_BYTES`]; any request at most [`MAX_REQUEST_VALUES`] values (33 million
//! empty `pairs` are 64 MiB on the wire and ~3.5 GB as structs); and a request that does not
//! decode is INVALID_ARGUMENT (the client's fault), not prost's default INTERNAL. Responses
//! (what a client decodes) are decoded as prost decodes them.

use std::marker::PhantomData;

use prost::bytes::Buf;
use prost::{Message, Name};
use tonic::Status;
use tonic::codec::{BufferSettings, Codec, DecodeBuf, Decoder};
use tonic_prost::ProstEncoder;

/// The size limit of a request that carries no image (a pose, a task document, a name).
pub const SMALL_REQUEST_BYTES: usize = 256 * 1024;
/// Most values (fields at any depth, packed numbers) one request may hold.
pub const MAX_REQUEST_VALUES: usize = 100_000;

/// prost's codec with the request guard; named by `codec_path` in build.rs.
#[derive(Debug, Clone)]
pub struct GuardedCodec<T, U> {
    _types: PhantomData<(T, U)>,
}

impl<T, U> Default for GuardedCodec<T, U> {
    fn default() -> Self {
        Self {
            _types: PhantomData,
        }
    }
}

impl<T, U> Codec for GuardedCodec<T, U>
where
    T: Message + Send + 'static,
    U: Message + Name + Default + Send + 'static,
{
    type Encode = T;
    type Decode = U;
    type Encoder = ProstEncoder<T>;
    type Decoder = GuardedDecoder<U>;

    fn encoder(&mut self) -> Self::Encoder {
        ProstEncoder::new(BufferSettings::default())
    }

    fn decoder(&mut self) -> Self::Decoder {
        GuardedDecoder { _type: PhantomData }
    }
}

/// Decodes `U`, checking it first when it is a request.
#[derive(Debug, Clone)]
pub struct GuardedDecoder<U> {
    _type: PhantomData<U>,
}

impl<U: Message + Name + Default> Decoder for GuardedDecoder<U> {
    type Item = U;
    type Error = Status;

    fn decode(&mut self, buf: &mut DecodeBuf<'_>) -> Result<Option<U>, Status> {
        let name = U::full_name();
        // By the contract's naming rule, what a server decodes is a `…Request`.
        if !name.ends_with("Request") {
            return U::decode(buf)
                .map(Some)
                .map_err(|error| Status::internal(error.to_string()));
        }
        let refuse = |error: prost::DecodeError| {
            Status::invalid_argument(format!("the request does not decode as {name}: {error}"))
        };
        let length = buf.remaining();
        check_size(&name, length)?;
        // tonic hands the whole message in one buffer; should it ever not, gather it first.
        if buf.chunk().len() == length {
            check_values(&name, buf.chunk())?;
            U::decode(buf).map(Some).map_err(refuse)
        } else {
            let whole = buf.copy_to_bytes(length);
            check_values(&name, &whole)?;
            U::decode(whole).map(Some).map_err(refuse)
        }
    }

    fn buffer_settings(&self) -> BufferSettings {
        BufferSettings::default()
    }
}

/// The size limit of a request of this message (fully qualified): `max_message_bytes` when it
/// can carry images, [`SMALL_REQUEST_BYTES`] otherwise. The one rule for gRPC (here) and for
/// HTTP bodies (the service's route table).
pub fn size_limit(message: &str, max_message_bytes: usize) -> usize {
    if crate::shape::carries_bytes(message) {
        max_message_bytes
    } else {
        SMALL_REQUEST_BYTES.min(max_message_bytes)
    }
}

/// A request without images is small (the service's message limit bounds the others).
fn check_size(name: &str, length: usize) -> Result<(), Status> {
    if length > size_limit(name, usize::MAX) {
        return Err(Status::resource_exhausted(format!(
            "a {name} carries no images and may be at most {SMALL_REQUEST_BYTES} bytes; this one is {length}"
        )));
    }
    Ok(())
}

/// A request holds a bounded number of values, counted on the wire.
fn check_values(name: &str, encoded: &[u8]) -> Result<(), Status> {
    if crate::shape::count_values(name, encoded, MAX_REQUEST_VALUES) > MAX_REQUEST_VALUES {
        return Err(Status::invalid_argument(format!(
            "a {name} may hold at most {MAX_REQUEST_VALUES} values (fields and numbers); this one holds more"
        )));
    }
    Ok(())
}
