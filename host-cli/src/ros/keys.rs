//! rmw_zenoh's names on the wire: the key expressions data and services
//! use, the liveliness tokens the ROS 2 graph is made of, and the
//! attachment every message carries. From rmw_zenoh's `docs/design.md`
//! and `rmw_zenoh_cpp/src/detail/liveliness_utils.cpp`.

/// The liveliness tokens' admin space.
pub const ADMIN_SPACE: &str = "@ros2_lv";

/// What a token is of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A node (`NN`).
    Node,
    /// A publisher (`MP`).
    Publisher,
    /// A subscription (`MS`).
    Subscription,
    /// A service server (`SS`).
    Service,
}

impl Kind {
    fn code(self) -> &'static str {
        match self {
            Kind::Node => "NN",
            Kind::Publisher => "MP",
            Kind::Subscription => "MS",
            Kind::Service => "SS",
        }
    }
}

/// A name in a token: every `/` becomes `%`; the empty namespace (`/`)
/// is `%` alone.
pub fn mangle(name: &str) -> String {
    if name.is_empty() || name == "/" {
        return "%".into();
    }
    name.replace('/', "%")
}

/// A ROS type `pkg/msg/Name` as the key expressions spell it:
/// `pkg::msg::dds_::Name_`.
pub fn dds_type(ros_type: &str) -> String {
    let mut parts = ros_type.split('/');
    match (parts.next(), parts.next(), parts.next()) {
        (Some(p), Some(k), Some(n)) => format!("{p}::{k}::dds_::{n}_"),
        _ => ros_type.to_string(),
    }
}

/// A topic's or service's data key: `<domain>/<name without its outer
/// slashes>/<dds type>/<hash>`.
pub fn data_key(domain: u32, name: &str, ros_type: &str, hash: &str) -> String {
    let n = name.trim_matches('/');
    format!("{domain}/{n}/{}/{hash}", dds_type(ros_type))
}

/// The quality of service in a token, as `qos_to_keyexpr` writes it:
/// each field left empty where it is rmw_zenoh's default (reliable,
/// volatile, keep last), the depth always.
pub fn qos(transient_local: bool, depth: u32) -> String {
    let durability = if transient_local { "1" } else { "" };
    format!(":{durability}:,{depth}:,:,:,,")
}

/// Who a token is for.
#[derive(Debug, Clone)]
pub struct NodeName {
    /// ROS domain.
    pub domain: u32,
    /// The Zenoh session's ID, as a string.
    pub zid: String,
    /// The node's namespace (`/`, or `/arm`).
    pub namespace: String,
    /// The node's name.
    pub name: String,
}

impl NodeName {
    /// The node's own token: `@ros2_lv/<domain>/<zid>/0/0/NN/%/<ns>/<name>`.
    pub fn node_token(&self) -> String {
        format!(
            "{ADMIN_SPACE}/{}/{}/0/0/{}/%/{}/{}",
            self.domain,
            self.zid,
            Kind::Node.code(),
            mangle(&self.namespace),
            mangle(&self.name)
        )
    }

    /// An entity's token: the node's, then its ID, kind, topic, type,
    /// hash and QoS.
    pub fn entity_token(
        &self,
        id: u32,
        kind: Kind,
        topic: &str,
        ros_type: &str,
        hash: &str,
        qos: &str,
    ) -> String {
        format!(
            "{ADMIN_SPACE}/{}/{}/0/{id}/{}/%/{}/{}/{}/{}/{hash}/{qos}",
            self.domain,
            self.zid,
            kind.code(),
            mangle(&self.namespace),
            mangle(&self.name),
            mangle(topic),
            dds_type(ros_type)
        )
    }

    /// `~/x` (or `x`, `/x`) resolved against the node: `/<ns>/<name>/x`.
    pub fn resolve(&self, name: &str) -> String {
        let ns = self.namespace.trim_end_matches('/');
        if let Some(private) = name.strip_prefix("~/") {
            format!("{ns}/{}/{private}", self.name)
        } else if name.starts_with('/') {
            name.to_string()
        } else {
            format!("{ns}/{name}")
        }
    }
}

/// The attachment of every message and reply, as rmw_zenoh's
/// `AttachmentData` serializes it with Zenoh's serializer: sequence number
/// and source timestamp (ns), little-endian i64s, then the 16-byte GID as
/// a sequence (its length, 16, as a one-byte varint, then the bytes).
pub fn attachment(sequence: i64, timestamp_ns: i64, gid: &[u8; 16]) -> Vec<u8> {
    let mut out = Vec::with_capacity(33);
    out.extend_from_slice(&sequence.to_le_bytes());
    out.extend_from_slice(&timestamp_ns.to_le_bytes());
    out.push(16);
    out.extend_from_slice(gid);
    out
}

/// An attachment read back: `(sequence, timestamp ns, gid)`.
pub fn parse_attachment(bytes: &[u8]) -> Option<(i64, i64, [u8; 16])> {
    let seq = i64::from_le_bytes(bytes.get(0..8)?.try_into().ok()?);
    let ts = i64::from_le_bytes(bytes.get(8..16)?.try_into().ok()?);
    if *bytes.get(16)? != 16 {
        return None;
    }
    let gid: [u8; 16] = bytes.get(17..33)?.try_into().ok()?;
    (bytes.len() == 33).then_some((seq, ts, gid))
}

/// A GID for an entity: 16 bytes from its token (two FNV-1a 64 hashes,
/// of the token and of it reversed). rmw_zenoh uses XXH3-128 of the
/// token; a GID only needs to be the same for the same entity.
pub fn gid(token: &str) -> [u8; 16] {
    let fnv = |bytes: &mut dyn Iterator<Item = u8>| {
        bytes.fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
        })
    };
    let a = fnv(&mut token.bytes());
    let b = fnv(&mut token.bytes().rev());
    let mut out = [0u8; 16];
    out[..8].copy_from_slice(&a.to_le_bytes());
    out[8..].copy_from_slice(&b.to_le_bytes());
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const ADD_TWO_INTS: &str =
        "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a";

    #[test]
    fn keys_and_tokens_are_those_of_rmw_zenohs_design_document() {
        // docs/design.md: "`add_two_ints` service with `DOMAIN_ID=2`".
        assert_eq!(
            data_key(
                2,
                "/add_two_ints",
                "example_interfaces/srv/AddTwoInts",
                ADD_TWO_INTS
            ),
            format!("2/add_two_ints/example_interfaces::srv::dds_::AddTwoInts_/{ADD_TWO_INTS}")
        );
        // Its service server's token (a node in the root namespace).
        let node = NodeName {
            domain: 0,
            zid: "f1eec80b0794deb18ff9ee5a0182029d".into(),
            namespace: "/".into(),
            name: "simple_service_server".into(),
        };
        assert_eq!(
            node.entity_token(
                10,
                Kind::Service,
                "/add_two_ints",
                "example_interfaces/srv/AddTwoInts",
                ADD_TWO_INTS,
                &qos(false, 10)
            ),
            format!(
                "@ros2_lv/0/f1eec80b0794deb18ff9ee5a0182029d/0/10/SS/%/%/simple_service_server/%add_two_ints/example_interfaces::srv::dds_::AddTwoInts_/{ADD_TWO_INTS}/::,10:,:,:,,"
            )
        );
        assert_eq!(
            node.node_token(),
            "@ros2_lv/0/f1eec80b0794deb18ff9ee5a0182029d/0/0/NN/%/%/simple_service_server"
        );
    }

    #[test]
    fn names_resolve_and_mangle_as_ros_does() {
        let node = NodeName {
            domain: 0,
            zid: "z".into(),
            namespace: "/lab".into(),
            name: "arm".into(),
        };
        assert_eq!(
            node.resolve("~/joint_trajectory"),
            "/lab/arm/joint_trajectory"
        );
        assert_eq!(node.resolve("joint_states"), "/lab/joint_states");
        assert_eq!(node.resolve("/joint_states"), "/joint_states");
        assert_eq!(mangle("/lab/arm/x"), "%lab%arm%x");
        assert_eq!(mangle("/"), "%");
        assert_eq!(qos(true, 1), ":1:,1:,:,:,,");
    }

    #[test]
    fn an_attachment_reads_back_and_has_zenohs_serializer_layout() {
        let gid = gid("@ros2_lv/0/z/0/1/MP/%/%/n/%t/a::msg::dds_::B_/h/::,10:,:,:,,");
        let a = attachment(7, -3, &gid);
        assert_eq!(a.len(), 8 + 8 + 1 + 16);
        assert_eq!(&a[..8], &7i64.to_le_bytes());
        assert_eq!(a[16], 16, "the GID's length, a one-byte varint");
        assert_eq!(parse_attachment(&a), Some((7, -3, gid)));
        assert_eq!(parse_attachment(&a[..32]), None);
        assert_ne!(gid, super::gid("another token"));
    }
}
