//! Request–reply services other than the planner's: a zenoh queryable that hands out each
//! query with its request decoded and checked ([`Bus::serve`], [`Service`], [`Call`]), and
//! the client half ([`Bus::call`], [`Bus::call_all`]). The goals of the robots and the tasks
//! of the dispatcher use them.
//!
//! As for plans ([`crate::bus::plan`]), a request is decoded by the encoding it carries and
//! answered in it (JSON when that encoding is not ours, so any client can read the error); an
//! error is a zenoh error reply carrying a [`PlanError`] with a stable code. A request larger
//! than the service takes is refused `too_large` before its values are checked. An empty
//! payload is read as the JSON object `{}`.

use std::marker::PhantomData;
use std::time::Duration;

use proto::codec::{self, CodecError, WireEncoding};
use proto::msg::{ErrorCode, Message, PlanError};
use zenoh::query::{Query, Queryable};

use crate::wire;
use crate::{Bus, TransportError, zenoh_err};

/// A bound on a request before its values are checked: why it is too large, if it is.
pub type Bound<R> = fn(&R) -> Option<String>;

impl Bus {
    /// Declares a queryable on `key` (a key expression, `*` allowed) serving requests `R`,
    /// refusing those that `bound` finds too large.
    ///
    /// # Errors
    /// A zenoh failure.
    pub async fn serve<R: Message>(
        &self,
        key: &str,
        bound: Bound<R>,
    ) -> Result<Service<R>, TransportError> {
        let queryable = self
            .session()
            .declare_queryable(key)
            .await
            .map_err(zenoh_err("queryable"))?;
        Ok(Service {
            queryable,
            key: key.to_owned(),
            bound,
            _request: PhantomData,
        })
    }

    /// Sends `request` to the queryable on `key` and waits at most `timeout` for the first
    /// reply, in the bus's encoding.
    ///
    /// # Errors
    /// [`CallError::Rejected`] with the service's error, [`CallError::NoAnswer`] when nothing
    /// answered, or a transport failure.
    pub async fn call<R: Message, A: Message>(
        &self,
        key: &str,
        request: &R,
        timeout: Duration,
    ) -> Result<A, CallError> {
        let replies = self.query(key, request, timeout).await?;
        let first = replies.recv_async().await;
        drain(replies);
        match first {
            Ok(reply) => answer_of(reply),
            Err(_) => Err(CallError::NoAnswer(key.to_owned())),
        }
    }

    /// Sends `request` to every queryable on `key` and gathers their replies until `timeout`,
    /// each with the key it came from.
    ///
    /// # Errors
    /// A transport failure; the replies themselves may each be an error.
    pub async fn call_all<R: Message, A: Message>(
        &self,
        key: &str,
        request: &R,
        timeout: Duration,
    ) -> Result<Vec<(String, Result<A, CallError>)>, CallError> {
        let replies = self.query(key, request, timeout).await?;
        let mut out = Vec::new();
        while let Ok(reply) = replies.recv_async().await {
            let from = match reply.result() {
                Ok(sample) => sample.key_expr().to_string(),
                Err(_) => String::new(),
            };
            out.push((from, answer_of(reply)));
        }
        Ok(out)
    }

    async fn query<R: Message>(
        &self,
        key: &str,
        request: &R,
        timeout: Duration,
    ) -> Result<zenoh::handlers::FifoChannelHandler<zenoh::query::Reply>, CallError> {
        let encoding = self.encoding();
        let payload = codec::encode(request, encoding).map_err(TransportError::from)?;
        self.query_bytes(key, payload, wire::encoding(encoding), timeout)
            .await
    }

    async fn query_bytes(
        &self,
        key: &str,
        payload: Vec<u8>,
        encoding: zenoh::bytes::Encoding,
        timeout: Duration,
    ) -> Result<zenoh::handlers::FifoChannelHandler<zenoh::query::Reply>, CallError> {
        Ok(self
            .session()
            .get(key)
            .payload(payload)
            .encoding(encoding)
            .timeout(timeout)
            .await
            .map_err(zenoh_err("query"))?)
    }

    /// Sends `payload`, marked `encoding` (a MIME type, which need not be one of ours), to
    /// `key` as a query and returns the first answer as it came, undecoded: what a client
    /// outside the fleet sees (the fuzzing bench sends garbage this way). `None`: nothing
    /// answered within `timeout`.
    ///
    /// # Errors
    /// The query could not be sent.
    pub async fn call_raw(
        &self,
        key: &str,
        payload: Vec<u8>,
        encoding: &str,
        timeout: Duration,
    ) -> Result<Option<RawAnswer>, CallError> {
        let encoding = zenoh::bytes::Encoding::from(encoding.to_owned());
        let replies = self.query_bytes(key, payload, encoding, timeout).await?;
        let first = replies.recv_async().await;
        drain(replies);
        let Ok(reply) = first else {
            return Ok(None);
        };
        Ok(Some(match reply.result() {
            Ok(sample) => RawAnswer {
                error: false,
                payload: sample.payload().to_bytes().to_vec(),
                encoding: sample.encoding().to_string(),
            },
            Err(err) => RawAnswer {
                error: true,
                payload: err.payload().to_bytes().to_vec(),
                encoding: err.encoding().to_string(),
            },
        }))
    }
}

/// An answer to a raw query ([`Bus::call_raw`]).
#[derive(Clone, Debug)]
pub struct RawAnswer {
    /// An error reply (a refusal) rather than an answer.
    pub error: bool,
    /// Its bytes.
    pub payload: Vec<u8>,
    /// Its encoding (MIME).
    pub encoding: String,
}

impl RawAnswer {
    /// The refusal it carries, decoded; `None` for an answer, or one that cannot be read.
    pub fn refusal(&self) -> Option<PlanError> {
        if !self.error {
            return None;
        }
        let marked = zenoh::bytes::Encoding::from(self.encoding.clone());
        wire::decode_marked::<PlanError>(&self.payload, &marked)
            .ok()
            .map(|(m, _)| m)
    }

    /// The answer decoded as `A`; `None` for a refusal or bytes that are not one.
    pub fn answer<A: Message>(&self) -> Option<A> {
        if self.error {
            return None;
        }
        let marked = zenoh::bytes::Encoding::from(self.encoding.clone());
        wire::decode_marked::<A>(&self.payload, &marked)
            .ok()
            .map(|(m, _)| m)
    }
}

/// Takes the replies after the first in the background, until the query is over: a query
/// that every agent answers (a robot none of them has) would otherwise send its later
/// replies to a closed channel, which zenoh logs as an error.
fn drain(replies: zenoh::handlers::FifoChannelHandler<zenoh::query::Reply>) {
    if let Ok(handle) = tokio::runtime::Handle::try_current() {
        handle.spawn(async move { while replies.recv_async().await.is_ok() {} });
    }
}

fn answer_of<A: Message>(reply: zenoh::query::Reply) -> Result<A, CallError> {
    match reply.result() {
        Ok(sample) => {
            let (m, _) = wire::decode_marked::<A>(&sample.payload().to_bytes(), sample.encoding())
                .map_err(TransportError::from)?;
            Ok(m)
        }
        Err(err) => {
            let (m, _) =
                wire::decode_marked::<PlanError>(&err.payload().to_bytes(), err.encoding())
                    .map_err(TransportError::from)?;
            Err(CallError::Rejected(m))
        }
    }
}

/// Why a call got no answer of the kind asked for.
#[derive(Debug, thiserror::Error)]
pub enum CallError {
    /// The service answered with an error.
    #[error("{}: {}", .0.error, .0.message)]
    Rejected(PlanError),
    /// Nothing answered on the key in time.
    #[error("nothing answered on {0} in time")]
    NoAnswer(String),
    /// The request did not get through, or the answer could not be read.
    #[error(transparent)]
    Transport(#[from] TransportError),
}

/// The server half: a queryable handing out calls.
pub struct Service<R> {
    queryable: Queryable<zenoh::handlers::FifoChannelHandler<Query>>,
    key: String,
    bound: Bound<R>,
    _request: PhantomData<fn() -> R>,
}

impl<R> std::fmt::Debug for Service<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Service")
            .field("key", &self.key)
            .finish_non_exhaustive()
    }
}

impl<R: Message> Service<R> {
    /// The next call, with its request decoded and checked (or the error to answer it
    /// with); `None` when the session closed.
    pub async fn next(&self) -> Option<(Call, Result<R, PlanError>)> {
        let query = self.queryable.recv_async().await.ok()?;
        Some(self.take(query))
    }

    /// The next call if one is waiting.
    pub fn try_next(&self) -> Option<(Call, Result<R, PlanError>)> {
        let query = self.queryable.try_recv().ok().flatten()?;
        Some(self.take(query))
    }

    fn take(&self, query: Query) -> (Call, Result<R, PlanError>) {
        let marked = query.encoding().cloned().unwrap_or_default();
        let encoding = wire::wire_of(&marked).unwrap_or(WireEncoding::Json);
        let bytes = query
            .payload()
            .map(|p| p.to_bytes().into_owned())
            .unwrap_or_default();
        let request = if bytes.is_empty() {
            decode(b"{}", &zenoh::bytes::Encoding::APPLICATION_JSON, self.bound)
        } else {
            decode(&bytes, &marked, self.bound)
        };
        (Call::new(query, encoding), request)
    }
}

/// Decodes a request marked with `marked`, bounds its size with `bound` (`too_large`), then
/// checks its values: what every request–reply service of the fleet, the planner's too, does
/// with a query's payload.
pub(crate) fn decode<R: Message>(
    bytes: &[u8],
    marked: &zenoh::bytes::Encoding,
    bound: impl FnOnce(&R) -> Option<String>,
) -> Result<R, PlanError> {
    let coded = |e: CodecError| PlanError::new(code_of(&e), e.to_string());
    let wire = wire::wire_of(marked)
        .ok_or_else(|| coded(CodecError::UnsupportedEncoding(marked.to_string())))?;
    let request: R = codec::decode_unchecked(bytes, wire).map_err(coded)?;
    if let Some(why) = bound(&request) {
        return Err(PlanError::new(ErrorCode::TooLarge, why));
    }
    codec::checked(request).map_err(coded)
}

/// One query, to be answered once.
pub struct Call {
    query: Query,
    encoding: WireEncoding,
    key: String,
}

impl std::fmt::Debug for Call {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Call")
            .field("key", &self.key)
            .field("encoding", &self.encoding)
            .finish_non_exhaustive()
    }
}

impl Call {
    /// The call of `query`, answered in `encoding`.
    pub(crate) fn new(query: Query, encoding: WireEncoding) -> Call {
        let key = query.key_expr().to_string();
        Call {
            query,
            encoding,
            key,
        }
    }

    /// The encoding the answer goes in.
    pub fn encoding(&self) -> WireEncoding {
        self.encoding
    }

    /// The key the query was sent to (for a queryable on `robots/*/goal`, which robot).
    pub fn key(&self) -> &str {
        &self.key
    }

    /// Answers with `answer` on the key the query was sent to (which must be a key, not a
    /// pattern).
    ///
    /// # Errors
    /// The answer cannot be encoded (then an `internal` error reply is sent instead) or the
    /// reply cannot be sent.
    pub async fn reply<A: Message>(self, answer: &A) -> Result<(), TransportError> {
        let key = self.key.clone();
        match self.reply_at(&key, answer).await {
            Err(TransportError::Codec(e)) => {
                let error = PlanError::new(ErrorCode::Internal, e.to_string());
                self.reject(&error).await?;
                Err(TransportError::Codec(e))
            }
            other => other,
        }
    }

    /// Answers with `answer` on `key` (one that the query's key expression matches); a call
    /// may be answered several times this way, once per key (a query on `robots/*/...`).
    ///
    /// # Errors
    /// The answer cannot be encoded or the reply cannot be sent.
    pub async fn reply_at<A: Message>(&self, key: &str, answer: &A) -> Result<(), TransportError> {
        let bytes = codec::encode(answer, self.encoding)?;
        self.query
            .reply(key.to_owned(), bytes)
            .encoding(wire::encoding(self.encoding))
            .await
            .map_err(zenoh_err("reply"))
    }

    /// Answers with `error` (a zenoh error reply).
    ///
    /// # Errors
    /// The error cannot be encoded or sent.
    pub async fn reject(&self, error: &PlanError) -> Result<(), TransportError> {
        let bytes = codec::encode(error, self.encoding)?;
        self.query
            .reply_err(bytes)
            .encoding(wire::encoding(self.encoding))
            .await
            .map_err(zenoh_err("error reply"))
    }
}

/// The error code of a request that could not be decoded.
pub fn code_of(e: &CodecError) -> ErrorCode {
    match e {
        CodecError::UnsupportedEncoding(_) => ErrorCode::UnsupportedEncoding,
        CodecError::UnsupportedVersion { .. } => ErrorCode::UnsupportedVersion,
        CodecError::Malformed { .. } | CodecError::Invalid { .. } | CodecError::Encode { .. } => {
            ErrorCode::InvalidRequest
        }
    }
}
