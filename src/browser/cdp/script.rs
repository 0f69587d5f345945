//! Running our scripts in the tab's isolated world, where the latest
//! observation's node table lives, and reading what they return.

use chromiumoxide::cdp::browser_protocol::page::CreateIsolatedWorldParams;
use chromiumoxide::cdp::js_protocol::runtime::{
    CallArgument, CallFunctionOnParams, EvaluateParams, ExceptionDetails, ExecutionContextId,
};
use serde::de::DeserializeOwned;

use super::Actor;
use crate::browser::BrowserError;

impl Actor {
    pub(super) async fn create_world(&self) -> Result<ExecutionContextId, BrowserError> {
        let page = &self.tab().page;
        let frame = self
            .call("the main frame", page.mainframe())
            .await?
            .ok_or_else(|| BrowserError::Protocol {
                what: "observation".into(),
                reason: "the tab has no main frame yet".into(),
            })?;
        let mut params = CreateIsolatedWorldParams::new(frame);
        params.world_name = Some("dreamscope".into());
        let world = self
            .page_call("Page.createIsolatedWorld", page.execute(params))
            .await?;
        Ok(world.result.execution_context_id)
    }

    pub(super) async fn world_or_new(&self) -> Result<ExecutionContextId, BrowserError> {
        match self.tab().world {
            Some(w) => Ok(w),
            None => self.create_world().await,
        }
    }

    pub(super) async fn evaluate<T: DeserializeOwned>(
        &self,
        world: ExecutionContextId,
        expression: &str,
        what: &str,
    ) -> Result<T, BrowserError> {
        let mut params = EvaluateParams::new(expression);
        params.context_id = Some(world);
        params.return_by_value = Some(true);
        params.await_promise = Some(true);
        let reply = self
            .page_call(what, self.tab().page.execute(params))
            .await?;
        if let Some(ex) = reply.result.exception_details {
            return Err(script_error(what, &ex));
        }
        decode(what, reply.result.result.value)
    }

    pub(super) async fn call_function<T: DeserializeOwned>(
        &self,
        world: ExecutionContextId,
        function: &str,
        args: Vec<serde_json::Value>,
        what: &str,
    ) -> Result<T, BrowserError> {
        let mut params = CallFunctionOnParams::new(function);
        params.execution_context_id = Some(world);
        params.arguments = Some(
            args.into_iter()
                .map(|v| CallArgument {
                    value: Some(v),
                    unserializable_value: None,
                    object_id: None,
                })
                .collect(),
        );
        params.return_by_value = Some(true);
        params.await_promise = Some(true);
        let reply = self
            .page_call(what, self.tab().page.execute(params))
            .await?;
        if let Some(ex) = reply.result.exception_details {
            return Err(script_error(what, &ex));
        }
        decode(what, reply.result.result.value)
    }
}

pub(super) fn script_error(what: &str, ex: &ExceptionDetails) -> BrowserError {
    let detail = ex
        .exception
        .as_ref()
        .and_then(|e| e.description.clone())
        .unwrap_or_else(|| ex.text.clone());
    BrowserError::Protocol {
        what: what.to_string(),
        reason: format!("script error: {}", tail(&detail, 300)),
    }
}

pub(super) fn decode<T: DeserializeOwned>(
    what: &str,
    value: Option<serde_json::Value>,
) -> Result<T, BrowserError> {
    serde_json::from_value(value.unwrap_or(serde_json::Value::Null)).map_err(|e| {
        BrowserError::Protocol {
            what: what.to_string(),
            reason: format!("unexpected result: {e}"),
        }
    })
}

/// The last `max` characters of `text`, on one line.
fn tail(text: &str, max: usize) -> String {
    let text = text.trim();
    let count = text.chars().count();
    let start = text
        .char_indices()
        .nth(count.saturating_sub(max))
        .map(|(i, _)| i)
        .unwrap_or(0);
    text[start..].replace('\n', " | ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tails_keep_the_end() {
        assert_eq!(tail("abc\ndef", 3), "def");
        assert_eq!(tail("ab", 10), "ab");
    }
}
