//! The render's shared secret, as both sides check it.

/// The longest token taken.
pub const MAX_TOKEN: usize = 1024;

/// A token as given on a command line or in `SPPM_TOKEN`: 1 to
/// [`MAX_TOKEN`] printable ASCII characters, no spaces (it travels as an
/// HTTP header value). An empty one was accepted, and let any peer in that
/// sent an empty one.
pub fn parse_token(s: &str) -> Result<String, String> {
    if s.is_empty() || s.len() > MAX_TOKEN || !s.bytes().all(|b| b.is_ascii_graphic()) {
        return Err(format!(
            "a token is 1 to {MAX_TOKEN} printable ASCII characters without spaces (this one has {} characters)",
            s.chars().count()
        ));
    }
    Ok(s.to_string())
}

/// Whether `presented` is `secret`, in a time that depends on neither
/// their contents nor their lengths: their BLAKE3 hashes are compared,
/// and `blake3::Hash`'s equality is constant-time.
pub fn same_token(presented: &str, secret: &str) -> bool {
    blake3::hash(presented.as_bytes()) == blake3::hash(secret.as_bytes())
}

/// `Err(why)` if `addr` names plain HTTP while TLS is asked for: the
/// token would go in clear text (before, `--tls-ca` with an explicit
/// `http://` did just that).
pub fn check_scheme(addr: &str, tls: bool) -> Result<(), PlainWithTls> {
    let plain = addr
        .get(..7)
        .is_some_and(|s| s.eq_ignore_ascii_case("http://"));
    if tls && plain {
        return Err(PlainWithTls);
    }
    Ok(())
}

/// An address written `http://` where TLS is asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "http:// with TLS asked for would send the token in clear text: give https:// or no scheme"
)]
pub struct PlainWithTls;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_are_checked_and_compared_whole() {
        assert!(parse_token("").is_err());
        assert!(parse_token("with space").is_err());
        assert!(parse_token(&"x".repeat(MAX_TOKEN + 1)).is_err());
        assert_eq!(parse_token("s3cret").unwrap(), "s3cret");
        assert!(same_token("s3cret", "s3cret"));
        assert!(!same_token("s3cre", "s3cret"));
        assert!(!same_token("", "s3cret"));
        assert!(check_scheme("HTTP://a:1", true).is_err());
        assert!(check_scheme("http://a:1", false).is_ok());
        assert!(check_scheme("https://a:1", true).is_ok());
        assert!(check_scheme("a:1", true).is_ok());
    }
}
