//! liftcell-ros2: the cell on ROS 2, from a pure-Rust client (no ROS installation needed).
//!
//! * [`msgs`]: the ROS 2 messages liftcell writes and reads, one definition each, shared by
//!   `liftcell export --mcap` and the live bridge; [`topics`]: a tick as those messages.
//! * [`frames`]: a `sensor_msgs/Image` + `CameraInfo` pair made into the cell's depth frame,
//!   with every way it can be wrong an error.
//! * With the `dds` feature (ros2-client on RustDDS):
//!   - [`camera`]: the ROS 2 camera source, on any backend (`camera: (source: Ros2((…)))`);
//!   - [`live`]: the cell's state published while it runs (`live: Some((…))`);
//!   - [`node`]: a camera node that publishes depth frames as a driver does (what
//!     `liftcell sdh-emulator --ros2-camera` uses to show the emulator's world).
//!
//! docs/ros2.md holds the topics, their types and QoS, and how a RealSense user starts.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod frames;
pub mod msgs;
pub mod topics;

#[cfg(feature = "dds")]
pub mod camera;
#[cfg(feature = "dds")]
pub mod live;
#[cfg(feature = "dds")]
pub mod node;

/// Why the cell could not speak ROS 2, or a message could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum Ros2Error {
    /// DDS refused a domain participant, a node, a topic, a publisher or a subscription.
    #[error("{0}")]
    Dds(String),
    /// A topic name that is not an absolute ROS 2 name.
    #[error("{0}")]
    Name(String),
    /// The camera sent no usable frame within its timeout.
    #[error("{0}")]
    Camera(String),
    /// A publisher or node thread could not be started.
    #[error("{what} thread: {source}")]
    Thread {
        /// Which thread.
        what: &'static str,
        /// The cause.
        source: std::io::Error,
    },
    /// A message that does not encode or decode as CDR.
    #[error("{0}")]
    Cdr(String),
    /// The hand's URDF cannot be read for the topic and link names.
    #[error("{0}")]
    Urdf(String),
}

#[cfg(feature = "dds")]
mod dds {
    use super::Ros2Error;
    use ros2_client::{Context, ContextOptions, Node, NodeName, NodeOptions};

    /// A ROS 2 node on `domain` named `name` (in the `/liftcell` namespace).
    pub fn node(domain: u16, name: &str) -> Result<Node, Ros2Error> {
        let context = Context::with_options(ContextOptions::new().domain_id(domain)).map_err(|e| Ros2Error::Dds(format!("DDS domain {domain}: {e:?}")))?;
        let name = NodeName::new("/liftcell", name).map_err(|e| Ros2Error::Name(format!("node name {name}: {e:?}")))?;
        context.new_node(name, NodeOptions::new().enable_rosout(false)).map_err(|e| Ros2Error::Dds(format!("ROS 2 node: {e:?}")))
    }

    /// The wall clock, ns since the Unix epoch.
    pub fn now_ns() -> u64 {
        crate::msgs::Time::now().ns()
    }

    /// The topic `name` (absolute) of ROS 2 type `ty` (`pkg/msg/Name`) on `node`.
    pub fn topic(node: &mut Node, name: &str, ty: &str, qos: &ros2_client::QosProfile) -> Result<ros2_client::dds::rustdds::Topic, Ros2Error> {
        node.create_topic(&crate::camera::ros_name(name)?, crate::camera::type_name(ty), qos).map_err(|e| Ros2Error::Dds(format!("{name}: {e:?}")))
    }
}
