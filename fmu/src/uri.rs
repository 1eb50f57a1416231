//! `fmuResourceLocation` URIs to paths. Hosts write `file:///abs/path`, `file:/abs/path`,
//! `file://localhost/abs/path`, with or without a trailing slash, percent-encoded or not.
//!
//! Parsing and percent-decoding are the `url` crate's; two checks stay here because the WHATWG
//! URL rules are lenient where FMI hosts must not be: `file:relative` would resolve to
//! `/relative`, and a malformed escape such as `%zz` would pass through as text.

use std::path::PathBuf;

/// Why a resource location is not a local `file:` URI.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum UriError {
    /// Another scheme, or no URI at all.
    #[error("resource location `{uri}` is not a file: URI")]
    NotFile {
        /// The location given.
        uri: String,
    },
    /// A host other than localhost.
    #[error("resource location `{uri}` names the remote host `{host}`")]
    RemoteHost {
        /// The location given.
        uri: String,
        /// Its host.
        host: String,
    },
    /// The path is not absolute.
    #[error("resource location `{uri}` is not an absolute path")]
    NotAbsolute {
        /// The location given.
        uri: String,
    },
    /// A `%` not followed by two hex digits.
    #[error("bad percent escape in `{uri}`")]
    BadEscape {
        /// The location given.
        uri: String,
    },
}

/// The local path of a `file:` URI; `Err` says why it is not one.
pub fn file_uri_to_path(uri: &str) -> Result<PathBuf, UriError> {
    let not_file = || UriError::NotFile { uri: uri.into() };
    let scheme_end = uri.find(':').ok_or_else(not_file)?;
    if !uri[..scheme_end].eq_ignore_ascii_case("file") {
        return Err(not_file());
    }
    if !uri[scheme_end + 1..].starts_with('/') {
        return Err(UriError::NotAbsolute { uri: uri.into() });
    }
    let b = uri.as_bytes();
    for (i, _) in uri.match_indices('%') {
        let hex = |k: usize| b.get(k).is_some_and(u8::is_ascii_hexdigit);
        if !(hex(i + 1) && hex(i + 2)) {
            return Err(UriError::BadEscape { uri: uri.into() });
        }
    }
    let url = url::Url::parse(uri).map_err(|_| not_file())?;
    match url.host_str() {
        None | Some("") | Some("localhost") => {}
        Some(host) => {
            return Err(UriError::RemoteHost {
                uri: uri.into(),
                host: host.into(),
            })
        }
    }
    url.to_file_path()
        .map_err(|()| UriError::NotAbsolute { uri: uri.into() })
}

/// The `file:` URI of an absolute path (percent-encoded as needed).
pub fn path_to_file_uri(path: &std::path::Path) -> Option<String> {
    url::Url::from_file_path(path).ok().map(String::from)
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

    #[test]
    fn paths_round_trip() {
        let p = std::path::Path::new("/tmp/a b/é");
        let uri = path_to_file_uri(p).unwrap();
        assert_eq!(file_uri_to_path(&uri).unwrap(), p);
    }
}
