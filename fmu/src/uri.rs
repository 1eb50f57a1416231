//! `fmuResourceLocation` URIs to paths. Hosts write `file:///abs/path`, `file:/abs/path`,
//! `file://localhost/abs/path`, with or without a trailing slash, percent-encoded or not.

use std::path::PathBuf;

/// The local path of a `file:` URI; `Err` says why it is not one.
pub fn file_uri_to_path(uri: &str) -> Result<PathBuf, String> {
    let rest = uri
        .strip_prefix("file:")
        .or_else(|| uri.strip_prefix("FILE:"))
        .ok_or_else(|| format!("resource location `{uri}` is not a file: URI"))?;
    let path = if let Some(after) = rest.strip_prefix("//") {
        // Authority: empty or localhost; anything else is a remote host.
        let slash = after.find('/').unwrap_or(after.len());
        let host = &after[..slash];
        if !(host.is_empty() || host.eq_ignore_ascii_case("localhost")) {
            return Err(format!(
                "resource location `{uri}` names the remote host `{host}`"
            ));
        }
        &after[slash..]
    } else {
        rest
    };
    if !path.starts_with('/') {
        return Err(format!("resource location `{uri}` is not an absolute path"));
    }
    Ok(PathBuf::from(percent_decode(path)?))
}

fn percent_decode(s: &str) -> Result<String, String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = s
                .get(i + 1..i + 3)
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| format!("bad percent escape in `{s}`"))?;
            out.push(hex);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| format!("`{s}` does not decode to UTF-8"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn usual_forms() {
        for (uri, path) in [
            ("file:///tmp/a%20b/resources", "/tmp/a b/resources"),
            ("file:///tmp/x/resources/", "/tmp/x/resources/"),
            ("file:/tmp/x/resources", "/tmp/x/resources"),
            ("file://localhost/tmp/x", "/tmp/x"),
            ("file://LOCALHOST/tmp/%C3%A9", "/tmp/é"),
        ] {
            assert_eq!(file_uri_to_path(uri).unwrap(), PathBuf::from(path), "{uri}");
        }
    }

    #[test]
    fn rejects_non_file_uris() {
        for uri in [
            "http://x/y",
            "file://server/share",
            "file:relative",
            "/tmp/x",
            "file:///a%zz",
        ] {
            assert!(file_uri_to_path(uri).is_err(), "{uri}");
        }
    }
}
