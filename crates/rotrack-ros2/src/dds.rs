//! The DDS side: a domain participant (through `ros2-client`, so the node shows in the ROS 2
//! graph), and readers and writers of whole CDR messages.
//!
//! Samples are the CDR bytes that `rotrack_ros::msgs` encodes and decodes ([`Cdr`]), so the same
//! codec serves MCAP, bag and DDS. A ROS 2 topic `/a/b` is the DDS topic `rt/a/b`; its type is the
//! message's with a `dds_` module and a trailing underscore (`sensor_msgs::msg::dds_::Image_`).

use std::time::Duration;

use bytes::Bytes;
use rustdds::no_key::{Decode, DefaultDecoder, DeserializerAdapter, SerializerAdapter};
use rustdds::policy::{Durability, History, Reliability};
use rustdds::{QosPolicies, QosPolicyBuilder, RepresentationIdentifier, TopicKind};

use crate::error::Ros2Error;

/// One serialised message: the 4-byte CDR encapsulation header and the body, as
/// `rotrack_ros::msgs` reads and writes them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Cdr(pub Vec<u8>);

/// Why a sample could not pass through [`RawCdr`].
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct CdrError(String);

/// The RustDDS adapter that moves [`Cdr`] bytes unchanged (the encapsulation header is RustDDS's
/// representation identifier on the wire).
pub struct RawCdr;

impl SerializerAdapter<Cdr> for RawCdr {
    type Error = CdrError;

    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }

    fn to_bytes(value: &Cdr) -> Result<Bytes, CdrError> {
        match value.0.get(..2) {
            Some([0x00, 0x01]) => Ok(Bytes::copy_from_slice(&value.0[4.min(value.0.len())..])),
            _ => Err(CdrError(
                "only little-endian plain CDR (encapsulation 00 01) is written".into(),
            )),
        }
    }
}

/// The decoder of [`RawCdr`]: puts the encapsulation header back in front of the body.
#[derive(Debug, Clone, Copy)]
pub struct RawCdrDecoder;

impl<'de> Decode<'de, Cdr> for RawCdrDecoder {
    type Error = CdrError;

    fn decode_bytes(self, body: &'de [u8], enc: RepresentationIdentifier) -> Result<Cdr, CdrError> {
        let header: [u8; 4] = if enc == RepresentationIdentifier::CDR_LE {
            [0x00, 0x01, 0x00, 0x00]
        } else if enc == RepresentationIdentifier::CDR_BE {
            [0x00, 0x00, 0x00, 0x00]
        } else {
            return Err(CdrError(format!(
                "representation {enc:?} is not plain CDR (XCDR1), the encoding of ROS 2"
            )));
        };
        let mut v = Vec::with_capacity(body.len() + 4);
        v.extend_from_slice(&header);
        v.extend_from_slice(body);
        Ok(Cdr(v))
    }
}

impl DeserializerAdapter<Cdr> for RawCdr {
    type Error = CdrError;
    type Decoded = Cdr;

    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[
            RepresentationIdentifier::CDR_LE,
            RepresentationIdentifier::CDR_BE,
        ]
    }

    fn transform_decoded(decoded: Cdr) -> Cdr {
        decoded
    }
}

impl DefaultDecoder<Cdr> for RawCdr {
    type Decoder = RawCdrDecoder;
    const DECODER: RawCdrDecoder = RawCdrDecoder;
}

/// A reader of one topic.
pub type Reader = rustdds::no_key::SimpleDataReader<Cdr, RawCdr>;
/// A writer of one topic.
pub type Writer = rustdds::no_key::DataWriter<Cdr, RawCdr>;

/// The QoS of a subscription: best effort (matches best-effort and reliable publishers, as sensor
/// drivers often publish best effort) with a short history, or, with `no_drop`, reliable with a
/// deep one (every sample, for tests and batch replays).
pub fn subscription_qos(no_drop: bool, transient_local: bool) -> QosPolicies {
    let b = QosPolicyBuilder::new();
    let b = if no_drop {
        b.reliability(Reliability::Reliable {
            max_blocking_time: Duration::from_millis(100).into(),
        })
        .history(History::KeepLast { depth: 1000 })
    } else {
        b.reliability(Reliability::BestEffort)
            .history(History::KeepLast { depth: 5 })
    };
    let b = if transient_local {
        // /tf_static is latched: a late subscriber still gets the transforms.
        b.reliability(Reliability::Reliable {
            max_blocking_time: Duration::from_millis(100).into(),
        })
        .durability(Durability::TransientLocal)
    } else {
        b.durability(Durability::Volatile)
    };
    b.build()
}

/// The QoS of a publisher: reliable, keep last `depth` (ROS 2's default profile is depth 10),
/// transient local for latched topics.
pub fn publisher_qos(depth: i32, transient_local: bool) -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(Reliability::Reliable {
            max_blocking_time: Duration::from_millis(200).into(),
        })
        .history(History::KeepLast { depth })
        .durability(if transient_local {
            Durability::TransientLocal
        } else {
            Durability::Volatile
        })
        .build()
}

/// The domain from `ROS_DOMAIN_ID` (0 when unset), checked as ROS 2 does (0..=232).
pub fn domain_from_env() -> Result<u16, Ros2Error> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(s) if s.trim().is_empty() => Ok(0),
        Ok(s) => match s.trim().parse::<u16>() {
            Ok(d) if d <= 232 => Ok(d),
            _ => Err(Ros2Error::Setup(format!(
                "ROS_DOMAIN_ID = `{s}` is not a domain id (0 to 232)"
            ))),
        },
    }
}

/// A participant on one domain, with one DDS publisher and subscriber for all topics.
pub struct Domain {
    context: ros2_client::Context,
    /// Keeps the ROS 2 node alive (its graph entry).
    _node: Option<ros2_client::Node>,
    participant: rustdds::DomainParticipant,
    publisher: rustdds::Publisher,
    subscriber: rustdds::Subscriber,
}

impl std::fmt::Debug for Domain {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Domain")
            .field("domain_id", &self.context.domain_id())
            .finish()
    }
}

impl Domain {
    /// Joins `domain_id` as the ROS 2 node `node_name` in `namespace` (`None`: a plain participant
    /// with no node, as a player is).
    pub fn join(domain_id: u16, node: Option<(&str, &str)>) -> Result<Self, Ros2Error> {
        let setup = |what: &str, e: String| Ros2Error::Setup(format!("{what}: {e}"));
        let context = ros2_client::Context::with_options(
            ros2_client::ContextOptions::new().domain_id(domain_id),
        )
        .map_err(|e| setup("cannot join the DDS domain", format!("{e:?}")))?;
        let node = match node {
            Some((name, namespace)) => {
                let name = ros2_client::NodeName::new(namespace, name).map_err(|e| {
                    setup(
                        "invalid node name or namespace",
                        format!("`{namespace}` / `{name}`: {e:?}"),
                    )
                })?;
                Some(
                    context
                        .new_node(name, ros2_client::NodeOptions::new().enable_rosout(false))
                        .map_err(|e| setup("cannot create the node", format!("{e:?}")))?,
                )
            }
            None => None,
        };
        let participant = context.domain_participant();
        let publisher = participant
            .create_publisher(&publisher_qos(10, false))
            .map_err(|e| setup("cannot create a DDS publisher", format!("{e:?}")))?;
        let subscriber = participant
            .create_subscriber(&subscription_qos(false, false))
            .map_err(|e| setup("cannot create a DDS subscriber", format!("{e:?}")))?;
        Ok(Domain {
            context,
            _node: node,
            participant,
            publisher,
            subscriber,
        })
    }

    /// The domain id.
    pub fn domain_id(&self) -> u16 {
        self.context.domain_id()
    }

    fn topic(
        &self,
        ros_name: &str,
        ros2_type: &str,
        qos: &QosPolicies,
    ) -> Result<rustdds::Topic, Ros2Error> {
        let type_name = rotrack_ros::msgs::dds_type_name(ros2_type).ok_or_else(|| {
            Ros2Error::Setup(format!("`{ros2_type}` is not a ROS 2 message type name"))
        })?;
        self.participant
            .create_topic(dds_topic(ros_name), type_name, qos, TopicKind::NoKey)
            .map_err(|e| Ros2Error::Setup(format!("cannot create topic {ros_name}: {e:?}")))
    }

    /// A reader of the ROS 2 topic `ros_name` (absolute, e.g. `/camera/imu`) of type `ros2_type`.
    pub fn reader(
        &self,
        ros_name: &str,
        ros2_type: &str,
        qos: QosPolicies,
    ) -> Result<Reader, Ros2Error> {
        let topic = self.topic(ros_name, ros2_type, &qos)?;
        self.subscriber
            .create_simple_datareader_no_key::<Cdr, RawCdr>(&topic, Some(qos))
            .map_err(|e| Ros2Error::Setup(format!("cannot subscribe to {ros_name}: {e:?}")))
    }

    /// A writer of the ROS 2 topic `ros_name` of type `ros2_type`.
    pub fn writer(
        &self,
        ros_name: &str,
        ros2_type: &str,
        qos: QosPolicies,
    ) -> Result<Writer, Ros2Error> {
        let topic = self.topic(ros_name, ros2_type, &qos)?;
        self.publisher
            .create_datawriter_no_key::<Cdr, RawCdr>(&topic, Some(qos))
            .map_err(|e| Ros2Error::Setup(format!("cannot publish {ros_name}: {e:?}")))
    }
}

/// The DDS topic of a ROS 2 topic: `rt` + the absolute name.
pub fn dds_topic(ros_name: &str) -> String {
    format!("rt{ros_name}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn raw_cdr_round_trips_and_refuses_other_encodings() {
        let msg = Cdr(vec![0, 1, 0, 0, 3, 0, 0, 0, b'h', b'i', 0]);
        let body = RawCdr::to_bytes(&msg).unwrap();
        assert_eq!(&body[..], &msg.0[4..]);
        let back = RawCdrDecoder
            .decode_bytes(&body, RepresentationIdentifier::CDR_LE)
            .unwrap();
        assert_eq!(back, msg);
        let be = RawCdrDecoder
            .decode_bytes(&body, RepresentationIdentifier::CDR_BE)
            .unwrap();
        assert_eq!(&be.0[..2], &[0, 0]);
        assert!(RawCdrDecoder
            .decode_bytes(&body, RepresentationIdentifier::PL_CDR_LE)
            .is_err());
        assert!(RawCdr::to_bytes(&Cdr(vec![0, 0, 0, 0])).is_err());
        assert!(RawCdr::to_bytes(&Cdr(vec![])).is_err());
    }

    #[test]
    fn dds_topic_names() {
        assert_eq!(dds_topic("/camera/imu"), "rt/camera/imu");
    }
}
