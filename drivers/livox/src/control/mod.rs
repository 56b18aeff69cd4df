//! SDK 1 control plane: the frame layer ([`frame`]: view, CRCs, `FrameRepr`), the typed
//! messages on top ([`message`]) and their small value types ([`values`]).

pub mod frame;
pub mod message;
pub mod values;

pub use frame::{CmdType, ControlFrame, FrameRepr};
pub use message::{Handshake, HeartbeatAck, Message, Push, Reply, Request};
pub use values::{
    BroadcastCode, BroadcastInfo, CommandId, Coordinate, Extrinsic, ImuRate, RetCode, ReturnMode,
    WorkState,
};
