//! Who a client is by its certificate: the names a client certificate carries, once the TLS
//! layer has verified it against the configured client CA.

use x509_cert::der::asn1::{Ia5StringRef, PrintableStringRef, Utf8StringRef};
use x509_cert::der::oid::db::rfc4519::CN;
use x509_cert::der::{Decode, Tag, Tagged};
use x509_cert::ext::pkix::SubjectAltName;
use x509_cert::ext::pkix::name::GeneralName;

/// The DNS names in the certificate's subjectAltName, then its subject's common names. Empty
/// for bytes that are not a certificate (a verified one always is).
pub fn names(der: &[u8]) -> Vec<String> {
    let Ok(certificate) = x509_cert::Certificate::from_der(der) else {
        return Vec::new();
    };
    let certificate = &certificate.tbs_certificate;
    let mut names = Vec::new();
    for alternative in certificate.filter::<SubjectAltName>().flatten() {
        for name in alternative.1.0 {
            if let GeneralName::DnsName(dns) = name {
                names.push(dns.to_string());
            }
        }
    }
    for attribute in certificate.subject.0.iter().flat_map(|rdn| rdn.0.iter()) {
        if attribute.oid != CN {
            continue;
        }
        let value = &attribute.value;
        let text = match value.tag() {
            Tag::Utf8String => Utf8StringRef::try_from(value)
                .ok()
                .map(|s| s.as_str().to_owned()),
            Tag::PrintableString => PrintableStringRef::try_from(value)
                .ok()
                .map(|s| s.as_str().to_owned()),
            Tag::Ia5String => Ia5StringRef::try_from(value)
                .ok()
                .map(|s| s.as_str().to_owned()),
            _ => None,
        };
        names.extend(text);
    }
    names
}

#[cfg(test)]
mod tests {
    use super::*;

    fn certificate(alternative_names: &[&str], common_name: &str) -> Vec<u8> {
        let mut params = rcgen::CertificateParams::new(
            alternative_names
                .iter()
                .map(|name| (*name).to_owned())
                .collect::<Vec<_>>(),
        )
        .unwrap();
        params
            .distinguished_name
            .push(rcgen::DnType::CommonName, common_name);
        let key = rcgen::KeyPair::generate().unwrap();
        params.self_signed(&key).unwrap().der().to_vec()
    }

    #[test]
    fn a_certificate_names_its_dns_alternatives_then_its_common_name() {
        assert_eq!(
            names(&certificate(
                &["robot.cell", "plc.cell"],
                "robot controller"
            )),
            ["robot.cell", "plc.cell", "robot controller"]
        );
        assert_eq!(names(&certificate(&[], "hmi")), ["hmi"]);
    }

    #[test]
    fn bytes_that_are_no_certificate_name_nobody() {
        assert!(names(b"").is_empty());
        assert!(names(&[0x30, 0x03, 0x02, 0x01, 0x01]).is_empty());
    }
}
