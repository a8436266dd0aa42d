//! Fuzz target: arbitrary text into the control socket's request parser, as the server would hand
//! it one line. Any line gives a request or an error (with the `id` echoed when it could be read),
//! never a panic; every reply built from either is one line of JSON that echoes the `id`; what
//! parses re-serialises (as `dancectl` would send it) to the same command — a `play` with a dance's
//! `spec` as well as one naming a routine.
#![no_main]

use danced::control::protocol::{err_reply, ok_reply, parse_request, request_line};
use libfuzzer_sys::fuzz_target;
use serde_json::Value;

/// Equal ids, except that a non-integer number may come back one rounding step off: serde_json's
/// default float parser (no `float_roundtrip` feature) is not exact (found by this target).
fn same_id(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) if x.is_f64() || y.is_f64() => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            x == y || ((x - y) / x).abs() < 1e-15
        }
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(a, b)| same_id(a, b))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len()
                && x.iter()
                    .all(|(k, a)| y.get(k).is_some_and(|b| same_id(a, b)))
        }
        _ => a == b,
    }
}

fn check_reply(reply: &str, id: &Value, ok: bool) {
    assert!(!reply.contains('\n'), "a reply is one line: {reply:?}");
    let v: Value = serde_json::from_str(reply).expect("a reply is JSON");
    assert!(
        same_id(v.get("id").expect("the reply has an id"), id),
        "the reply echoes the id {id}"
    );
    assert_eq!(v.get("ok"), Some(&Value::Bool(ok)));
}

fuzz_target!(|data: &[u8]| {
    let Ok(line) = std::str::from_utf8(data) else {
        return;
    };
    match parse_request(line) {
        Ok(req) => {
            let again =
                parse_request(&request_line(7, &req.command)).expect("dancectl's line parses");
            assert_eq!(again.command, req.command);
            assert_eq!(again.id, Value::from(7u64));
            check_reply(
                &ok_reply(&req.id, serde_json::json!({"state": "idle"})),
                &req.id,
                true,
            );
        }
        Err((id, err)) => {
            assert!(!err.message.is_empty());
            // The message quotes at most a bounded piece of the input.
            assert!(
                err.message.len() <= 256 + 64,
                "message of {} bytes",
                err.message.len()
            );
            check_reply(&err_reply(&id, &err), &id, false);
        }
    }
});
