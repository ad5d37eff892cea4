"""Motion-capture ingestion: one `MocapSource` interface, backends chosen by config.

Backends: `motioncapture` (Vicon, OptiTrack, Qualisys, VRPN through the motioncapture
library), `udp` (our simple JSON pose stream, see `gcs.mocap.udp_stream`) and the mocap
emulator (`gcs.mocap.emulator`) that publishes the poses of emulated vehicles with noise,
latency, a rate and dropouts. Poses are ENU world, quaternions wxyz body(FLU)->world.
"""
