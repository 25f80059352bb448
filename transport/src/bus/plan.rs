//! Both halves of the plan call on `fleet/<ns>/planner/plan`: a zenoh query carrying a
//! [`PlanRequest`], answered by a [`Plan`] or, as a zenoh error reply, a [`PlanError`] with a
//! stable code.
//!
//! The client half is [`Bus::request_plan`]. The server half is [`Bus::serve_plans`]: a
//! [`PlanServer`] hands out each query as a [`PlanCall`] whose request is already decoded by
//! the encoding it carries (with its values checked), and which is answered in that encoding
//! (JSON for a payload whose encoding is not ours, so that any client can read the error).
//! A request larger than the server's [`PlanLimits`] is refused `too_large` before its shapes
//! are checked or built, so that no request makes unbounded work on the server's task.

use std::time::Duration;

use proto::codec::{self, WireEncoding};
use proto::msg::{ErrorCode, Plan, PlanError, PlanLimits, PlanRequest};
use zenoh::query::{Query, Queryable};

use crate::bus::service::{self, Call};
use crate::wire;
use crate::{Bus, TransportError, zenoh_err};

impl Bus {
    /// Sends a plan request to `fleet/<ns>/planner/plan` and waits at most `timeout` for the
    /// reply, in the bus's encoding.
    ///
    /// # Errors
    /// [`PlanCallError::Rejected`] with the service's [`PlanError`], or a transport failure.
    pub async fn request_plan(
        &self,
        request: &PlanRequest,
        timeout: Duration,
    ) -> Result<Plan, PlanCallError> {
        let encoding = self.encoding();
        let payload = codec::encode(request, encoding).map_err(TransportError::from)?;
        let replies = self
            .session
            .get(self.keys().plan())
            .payload(payload)
            .encoding(wire::encoding(encoding))
            .timeout(timeout)
            .await
            .map_err(zenoh_err("plan query"))?;
        match replies.recv_async().await {
            Ok(reply) => match reply.result() {
                Ok(sample) => {
                    let (m, _) = wire::decode_marked::<Plan>(
                        &sample.payload().to_bytes(),
                        sample.encoding(),
                    )
                    .map_err(TransportError::from)?;
                    Ok(m)
                }
                Err(err) => {
                    let (m, _) =
                        wire::decode_marked::<PlanError>(&err.payload().to_bytes(), err.encoding())
                            .map_err(TransportError::from)?;
                    Err(PlanCallError::Rejected(m))
                }
            },
            Err(_) => Err(PlanCallError::Transport(TransportError::Timeout(format!(
                "no planner answered on {} within {timeout:?} (is `planner serve` running in namespace `{}`?)",
                self.keys().plan(),
                self.config().namespace
            )))),
        }
    }

    /// Declares the planner's queryable on `fleet/<ns>/planner/plan`, refusing requests
    /// larger than `limits`.
    ///
    /// # Errors
    /// A zenoh failure.
    pub async fn serve_plans(&self, limits: PlanLimits) -> Result<PlanServer, TransportError> {
        let key = self.keys().plan();
        let queryable = self
            .session()
            .declare_queryable(&key)
            .await
            .map_err(zenoh_err("queryable"))?;
        Ok(PlanServer {
            queryable,
            key,
            limits,
        })
    }
}

/// Why a plan request got no plan.
#[derive(Debug, thiserror::Error)]
pub enum PlanCallError {
    /// The service answered with an error.
    #[error("{}: {}", .0.error, .0.message)]
    Rejected(PlanError),
    /// The request did not get through.
    #[error(transparent)]
    Transport(#[from] TransportError),
}

/// The server half of the plan call: the planner's queryable.
pub struct PlanServer {
    queryable: Queryable<zenoh::handlers::FifoChannelHandler<Query>>,
    key: String,
    limits: PlanLimits,
}

impl std::fmt::Debug for PlanServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlanServer")
            .field("key", &self.key)
            .field("limits", &self.limits)
            .finish()
    }
}

impl PlanServer {
    /// The key it answers on.
    pub fn key(&self) -> &str {
        &self.key
    }

    /// The next query, and its request decoded and checked (or the error to answer it with);
    /// `None` when the session closed.
    pub async fn next(&self) -> Option<(PlanCall, Result<PlanRequest, PlanError>)> {
        let query = self.queryable.recv_async().await.ok()?;
        // Decode by the encoding the request carries; answer in it (JSON if it is not ours).
        let marked = query.encoding().cloned().unwrap_or_default();
        let encoding = wire::wire_of(&marked).unwrap_or(WireEncoding::Json);
        let bytes = query
            .payload()
            .map(|p| p.to_bytes().into_owned())
            .unwrap_or_default();
        let request = self.decode(&bytes, &marked);
        let call = PlanCall {
            call: Call::new(query, encoding),
            key: self.key.clone(),
        };
        Some((call, request))
    }

    /// Decodes a request, bounds its size, then checks its values.
    fn decode(
        &self,
        bytes: &[u8],
        marked: &zenoh::bytes::Encoding,
    ) -> Result<PlanRequest, PlanError> {
        service::decode(bytes, marked, |r: &PlanRequest| r.exceeds(&self.limits))
    }

    /// Undeclares the queryable.
    ///
    /// # Errors
    /// A zenoh failure.
    pub async fn close(self) -> Result<(), TransportError> {
        self.queryable
            .undeclare()
            .await
            .map_err(zenoh_err("undeclaring the queryable"))
    }
}

/// One plan query, to be answered once (a [`Call`] answered on the planner's key).
pub struct PlanCall {
    call: Call,
    key: String,
}

impl std::fmt::Debug for PlanCall {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlanCall")
            .field("encoding", &self.call.encoding())
            .finish_non_exhaustive()
    }
}

impl PlanCall {
    /// The encoding the answer goes in.
    pub fn encoding(&self) -> WireEncoding {
        self.call.encoding()
    }

    /// Answers with `plan`.
    ///
    /// # Errors
    /// The plan cannot be encoded (then an `internal` error reply is sent instead) or the
    /// reply cannot be sent.
    pub async fn reply(self, plan: &Plan) -> Result<(), TransportError> {
        match self.call.reply_at(&self.key, plan).await {
            Err(TransportError::Codec(e)) => {
                let error = PlanError::new(ErrorCode::Internal, e.to_string());
                self.call.reject(&error).await?;
                Err(TransportError::Codec(e))
            }
            other => other,
        }
    }

    /// Answers with `error` (a zenoh error reply).
    ///
    /// # Errors
    /// The error cannot be encoded or sent.
    pub async fn reject(self, error: &PlanError) -> Result<(), TransportError> {
        self.call.reject(error).await
    }
}
