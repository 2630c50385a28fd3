//! The render's shared secret, as both sides check it.

/// The longest token taken.
pub const MAX_TOKEN: usize = 1024;

/// The environment variable both binaries read the token from.
pub const TOKEN_ENV: &str = "SPPM_TOKEN";

/// Why a token was refused. It never holds the token, nor any part of it:
/// clap's own message for a refused value quotes the value, and printed a
/// secret with a trailing newline whole.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum TokenError {
    #[error("it is empty")]
    Empty,
    #[error("it has {0} characters, more than {MAX_TOKEN}")]
    TooLong(usize),
    #[error(
        "its character {at} of {len} is {what}: a token is printable ASCII without spaces (one trailing line break is dropped)"
    )]
    Character {
        at: usize,
        len: usize,
        what: &'static str,
    },
}

/// A token as given on a command line or in `SPPM_TOKEN`: 1 to
/// [`MAX_TOKEN`] printable ASCII characters, no spaces (it travels as an
/// HTTP header value). One trailing line break (`\n` or `\r\n`) is
/// dropped: `kubectl create secret --from-file` and most editors leave one
/// after the secret, and both sides drop it alike. An empty token was
/// accepted once, and let in any peer that sent an empty one.
pub fn parse_token(s: &str) -> Result<String, TokenError> {
    let s = s
        .strip_suffix("\r\n")
        .or_else(|| s.strip_suffix('\n'))
        .unwrap_or(s);
    let len = s.chars().count();
    if s.is_empty() {
        return Err(TokenError::Empty);
    }
    if s.len() > MAX_TOKEN {
        return Err(TokenError::TooLong(len));
    }
    if let Some((i, c)) = s.chars().enumerate().find(|(_, c)| !c.is_ascii_graphic()) {
        let what = match c {
            ' ' => "a space",
            '\t' => "a tab",
            '\n' | '\r' => "a line break",
            c if c.is_ascii_control() => "a control character",
            _ => "not ASCII",
        };
        return Err(TokenError::Character {
            at: i + 1,
            len,
            what,
        });
    }
    Ok(s.to_string())
}

/// [`parse_token`] for clap (`value_parser = TokenParser`): its message
/// names where the token came from (`SPPM_TOKEN` or the flag) and what is
/// wrong with it, never the token.
#[derive(Clone, Copy, Debug)]
pub struct TokenParser;

impl clap::builder::TypedValueParser for TokenParser {
    type Value = String;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> Result<String, clap::Error> {
        let flag = arg
            .and_then(|a| a.get_long())
            .map_or("--token".to_string(), |l| format!("--{l}"));
        let from = if std::env::var_os(TOKEN_ENV).is_some_and(|e| e == value) {
            TOKEN_ENV.to_string()
        } else {
            flag
        };
        let refused = |why: String| {
            let mut e = clap::Error::raw(
                clap::error::ErrorKind::ValueValidation,
                format!("the token in {from} is refused: {why} (the token is not shown)\n"),
            );
            e = e.with_cmd(cmd);
            e
        };
        let s = value
            .to_str()
            .ok_or_else(|| refused("it is not UTF-8".into()))?;
        parse_token(s).map_err(|e| refused(e.to_string()))
    }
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
        assert_eq!(parse_token(""), Err(TokenError::Empty));
        assert_eq!(parse_token("\n"), Err(TokenError::Empty));
        assert!(parse_token("with space").is_err());
        assert!(parse_token(&"x".repeat(MAX_TOKEN + 1)).is_err());
        assert_eq!(parse_token("s3cret").unwrap(), "s3cret");
        assert_eq!(parse_token("s3cret\n").unwrap(), "s3cret");
        assert_eq!(parse_token("s3cret\r\n").unwrap(), "s3cret");
        let twice = parse_token("s3cret\n\n").unwrap_err();
        assert_eq!(
            twice,
            TokenError::Character {
                at: 7,
                len: 7,
                what: "a line break"
            }
        );
        assert!(!twice.to_string().contains("s3cret"));
        assert!(same_token("s3cret", "s3cret"));
        assert!(!same_token("s3cre", "s3cret"));
        assert!(!same_token("", "s3cret"));
        assert!(check_scheme("HTTP://a:1", true).is_err());
        assert!(check_scheme("http://a:1", false).is_ok());
        assert!(check_scheme("https://a:1", true).is_ok());
        assert!(check_scheme("a:1", true).is_ok());
    }
}
