//! An error's chain of causes in words, for the messages that name a
//! worker's fault (the policy's and the connection's alike).

/// A status's message and every cause under it: a bare "transport error"
/// hid whether the port was closed, the worker crashed mid-call or spoke
/// another protocol.
pub fn status_text(s: &tonic::Status) -> String {
    use std::error::Error;
    let mut chain = Vec::new();
    if let Some(source) = s.source() {
        add_causes(&mut chain, source);
    }
    // The message is often the last cause's text, said again on top.
    if chain.iter().any(|p| p.contains(s.message())) {
        return chain.join(": ");
    }
    let mut parts = vec![s.message().to_string()];
    parts.extend(
        chain
            .into_iter()
            .filter(|p| !s.message().contains(p.as_str())),
    );
    parts.join(": ")
}

/// An error and every cause under it, each said once.
pub fn causes(e: &dyn std::error::Error) -> String {
    let mut parts = Vec::new();
    add_causes(&mut parts, e);
    parts.join(": ")
}

fn add_causes(parts: &mut Vec<String>, e: &dyn std::error::Error) {
    let mut next = Some(e);
    while let Some(c) = next {
        let text = c.to_string();
        if !text.is_empty() && !parts.iter().any(|p| p.contains(&text)) {
            parts.push(text);
        }
        next = c.source();
    }
}
