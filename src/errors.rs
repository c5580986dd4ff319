//! Errors as text: the one place an error and its causes become a message
//! (rejection reasons in the manifests, details of a wrapping error).
//!
//! The library's error enums keep their cause as `source` and do not repeat
//! it in their own message; [`chain`] joins the message of an error and of
//! every cause below it, as the CLI prints them.

/// `error: cause: cause of the cause …`
pub fn chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        s.push_str(": ");
        s.push_str(&c.to_string());
        cause = c.source();
    }
    s
}

#[cfg(test)]
mod tests {
    #[derive(Debug, thiserror::Error)]
    #[error("outer")]
    struct Outer(#[source] std::io::Error);

    #[test]
    fn chain_lists_every_cause_once() {
        let e = Outer(std::io::Error::other("inner"));
        assert_eq!(super::chain(&e), "outer: inner");
    }
}
