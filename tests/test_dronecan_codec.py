"""The fast DroneCAN codec is bit-exact against the ``dronecan`` package, both directions.

For random messages of every type used (hypothesis), on classic CAN and CAN FD:
(1) our frames == the dronecan package's frames (CAN ID and every data byte);
(2) the dronecan package's frames, reassembled and decoded by us, give the values the
    dronecan package itself decodes.
"""

from __future__ import annotations

import dataclasses
import math
import struct

import dronecan
import pytest
from dronecan import uavcan
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.links.dronecan import messages as M
from autopilot.links.dronecan import transport as T
from autopilot.links.dronecan.bits import BitWriter

f64 = st.floats(width=64)
f32 = st.floats(width=32)  # NaN and infinities included
# float16 fields: any float32 value, including beyond the float16 range (saturated cast),
# subnormals and values that round across a half-precision boundary.
f16 = st.floats(width=32)
nav_strategy = st.builds(
    M.GlobalNavigationSolution,
    timestamp_us=st.integers(0, 2**56 - 1),
    longitude=f64, latitude=f64, height_ellipsoid=f32, height_msl=f32, height_agl=f32,
    height_baro=f32, qnh_hpa=f16,
    orientation_xyzw=st.tuples(f32, f32, f32, f32),
    pose_covariance=st.lists(f16, max_size=36).map(tuple),
    linear_velocity_body=st.tuples(f32, f32, f32),
    angular_velocity_body=st.tuples(f32, f32, f32),
    linear_acceleration_body=st.tuples(f16, f16, f16),
    velocity_covariance=st.lists(f16, max_size=36).map(tuple),
)
raw_strategy = st.builds(M.RawCommand, st.lists(st.integers(-8192, 8191), max_size=20).map(tuple))
status_strategy = st.builds(
    M.EscStatus, st.integers(0, 2**32 - 1), f16, f16, f16, st.integers(-(2**17), 2**17 - 1),
    st.integers(0, 127), st.integers(0, 31))
array_strategy = st.builds(M.ArrayCommand, st.lists(st.builds(
    M.ActuatorCommand, st.integers(0, 255), st.integers(0, 255), f16), max_size=15).map(tuple))
actuator_status_strategy = st.builds(M.ActuatorStatus, st.integers(0, 255), f16, f16, f16,
                                     st.integers(0, 127))
f32x3 = st.tuples(f32, f32, f32)
f16x3 = st.tuples(f16, f16, f16)
imu_strategy = st.builds(
    M.RawImu, timestamp_us=st.integers(0, 2**56 - 1), integration_interval=f32,
    rate_gyro_latest=f16x3, rate_gyro_integral=f32x3, accelerometer_latest=f16x3,
    accelerometer_integral=f32x3, covariance=st.lists(f16, max_size=36).map(tuple))
mag_strategy = st.builds(M.MagneticFieldStrength2, st.integers(0, 255), f16x3,
                         st.lists(f16, max_size=9).map(tuple))
pressure_strategy = st.builds(M.StaticPressure, f32, f16)
temperature_strategy = st.builds(M.StaticTemperature, f16, f16)
node_strategy = st.builds(M.NodeStatus, st.integers(0, 2**32 - 1), st.integers(0, 3),
                          st.integers(0, 7), st.integers(0, 7), st.integers(0, 65535))


def to_dronecan(m: object) -> object:
    if isinstance(m, M.GlobalNavigationSolution):
        d = uavcan.navigation.GlobalNavigationSolution()
        d.timestamp.usec = m.timestamp_us
        for name in ("longitude", "latitude", "height_ellipsoid", "height_msl", "height_agl",
                     "height_baro", "qnh_hpa"):
            setattr(d, name, getattr(m, name))
        for name in ("orientation_xyzw", "pose_covariance", "linear_velocity_body",
                     "angular_velocity_body", "linear_acceleration_body", "velocity_covariance"):
            setattr(d, name, list(getattr(m, name)))
        return d
    if isinstance(m, M.RawCommand):
        return uavcan.equipment.esc.RawCommand(cmd=list(m.cmd))
    if isinstance(m, M.EscStatus):
        return uavcan.equipment.esc.Status(
            error_count=m.error_count, voltage=m.voltage, current=m.current,
            temperature=m.temperature, rpm=m.rpm, power_rating_pct=m.power_rating_pct,
            esc_index=m.esc_index)
    if isinstance(m, M.ArrayCommand):
        return uavcan.equipment.actuator.ArrayCommand(commands=[
            uavcan.equipment.actuator.Command(actuator_id=c.actuator_id,
                                              command_type=c.command_type,
                                              command_value=c.command_value)
            for c in m.commands])
    if isinstance(m, M.ActuatorStatus):
        return uavcan.equipment.actuator.Status(
            actuator_id=m.actuator_id, position=m.position, force=m.force, speed=m.speed,
            power_rating_pct=m.power_rating_pct)
    if isinstance(m, M.RawImu):
        d = uavcan.equipment.ahrs.RawIMU()
        d.timestamp.usec = m.timestamp_us
        d.integration_interval = m.integration_interval
        for name in ("rate_gyro_latest", "rate_gyro_integral", "accelerometer_latest",
                     "accelerometer_integral", "covariance"):
            setattr(d, name, list(getattr(m, name)))
        return d
    if isinstance(m, M.MagneticFieldStrength2):
        return uavcan.equipment.ahrs.MagneticFieldStrength2(
            sensor_id=m.sensor_id, magnetic_field_ga=list(m.magnetic_field_ga),
            magnetic_field_covariance=list(m.magnetic_field_covariance))
    if isinstance(m, M.StaticPressure):
        return uavcan.equipment.air_data.StaticPressure(
            static_pressure=m.static_pressure,
            static_pressure_variance=m.static_pressure_variance)
    if isinstance(m, M.StaticTemperature):
        return uavcan.equipment.air_data.StaticTemperature(
            static_temperature=m.static_temperature,
            static_temperature_variance=m.static_temperature_variance)
    assert isinstance(m, M.NodeStatus)
    return uavcan.protocol.NodeStatus(
        uptime_sec=m.uptime_sec, health=m.health, mode=m.mode, sub_mode=m.sub_mode,
        vendor_specific_status_code=m.vendor_specific_status_code)


def flatten(d: object) -> list[float]:
    """Every leaf value of a dronecan message, in field order."""
    out: list[float] = []
    if isinstance(d, dronecan.transport.VoidValue):  # padding (actuator.Status's void1)
        return out
    if isinstance(d, dronecan.transport.PrimitiveValue):
        return [d.value]
    fields = dronecan.get_fields(d) if hasattr(d, "_fields") else None
    if fields is None:
        if hasattr(d, "__len__") and not isinstance(d, (str, bytes)):
            for item in d:
                out.extend(flatten(item))
        else:
            out.append(d)  # type: ignore[arg-type]
        return out
    for v in fields.values():
        out.extend(flatten(v))
    return out


def ours_flat(m: object) -> list[float]:
    out: list[float] = []
    for name in m.__slots__:  # type: ignore[attr-defined]
        v = getattr(m, name)
        if isinstance(v, tuple):
            for item in v:  # numbers, or messages nested in an array (ArrayCommand)
                out.extend(ours_flat(item) if hasattr(item, "__slots__") else [item])
        else:
            out.append(v)
    return out


def same_bits(a: list[float], b: list[float]) -> bool:
    """Equal values, NaN == NaN, and -0.0 distinct from 0.0 (bit-exact)."""
    if len(a) != len(b):
        return False
    for x, y in zip(a, b, strict=True):
        if isinstance(x, float) or isinstance(y, float):
            if struct.pack("<d", float(x)) != struct.pack("<d", float(y)):
                if not (math.isnan(x) and math.isnan(y)):
                    return False
        elif x != y:
            return False
    return True


def check(m: object, mtype: M.MessageType, fd: bool) -> None:
    src, tid, prio = 23, 17, 12
    # (1) encode: our frames == dronecan's frames
    can_id, frames = T.to_frames(mtype, mtype.encode(m, not fd), src, tid, prio, fd)
    tr = dronecan.transport.Transfer(payload=to_dronecan(m), source_node_id=src,
                                     transfer_id=tid, transfer_priority=prio, canfd=fd)
    ref_frames = tr.to_frames()
    assert [bytes(f.bytes) for f in ref_frames] == frames
    assert all(f.message_id == can_id for f in ref_frames)
    # (2) decode: dronecan's frames through our reassembler and decoder == dronecan's decode
    r = T.Reassembler(M.BY_DTID)
    got = None
    for f in ref_frames:
        got = r.feed(f.message_id, bytes(f.bytes), True, fd, 0.0) or got
    assert got is not None and got.source == src and got.transfer_id == tid
    ours = mtype.decode(got.payload, not fd)
    back = dronecan.transport.Transfer()
    back.from_frames(ref_frames)
    assert same_bits(ours_flat(ours), flatten(back.payload))


@settings(max_examples=300)
@given(nav_strategy, st.booleans())
def test_navigation_solution(m: M.GlobalNavigationSolution, fd: bool) -> None:
    check(m, M.NAV, fd)


@settings(max_examples=300)
@given(raw_strategy, st.booleans())
def test_raw_command(m: M.RawCommand, fd: bool) -> None:
    check(m, M.RAW_COMMAND, fd)


@settings(max_examples=300)
@given(status_strategy, st.booleans())
def test_esc_status(m: M.EscStatus, fd: bool) -> None:
    check(m, M.ESC_STATUS, fd)


@settings(max_examples=200)
@given(node_strategy, st.booleans())
def test_node_status(m: M.NodeStatus, fd: bool) -> None:
    check(m, M.NODE_STATUS, fd)


@settings(max_examples=200)
@given(array_strategy, st.booleans())
def test_actuator_array_command(m: M.ArrayCommand, fd: bool) -> None:
    check(m, M.ARRAY_COMMAND, fd)


@settings(max_examples=200)
@given(actuator_status_strategy, st.booleans())
def test_actuator_status(m: M.ActuatorStatus, fd: bool) -> None:
    check(m, M.ACTUATOR_STATUS, fd)


@settings(max_examples=300)
@given(imu_strategy, st.booleans())
def test_raw_imu(m: M.RawImu, fd: bool) -> None:
    check(m, M.RAW_IMU, fd)


@settings(max_examples=200)
@given(mag_strategy, st.booleans())
def test_magnetic_field_strength2(m: M.MagneticFieldStrength2, fd: bool) -> None:
    check(m, M.MAG2, fd)


@settings(max_examples=200)
@given(pressure_strategy, st.booleans())
def test_static_pressure(m: M.StaticPressure, fd: bool) -> None:
    check(m, M.STATIC_PRESSURE, fd)


@settings(max_examples=200)
@given(temperature_strategy, st.booleans())
def test_static_temperature(m: M.StaticTemperature, fd: bool) -> None:
    check(m, M.STATIC_TEMPERATURE, fd)


def test_sensor_message_sizes() -> None:
    # RawIMU: 56 + 32 + 3*16 + 3*32 + 3*16 + 3*32 = 376 bits = 47 bytes with no covariance,
    # + 2 CRC = 49 bytes at 7 per classic frame = 7 frames; StaticPressure 32 + 16 = 48 bits:
    # 6 bytes, one frame; MagneticFieldStrength2 8 + 48 bits = 7 bytes, one frame.
    imu = M.RawImu(1, 0.005, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert len(M.encode_raw_imu(imu)) == 47
    assert len(T.to_frames(M.RAW_IMU, M.encode_raw_imu(imu), 20, 0, 13)[1]) == 7
    assert len(M.encode_static_pressure(M.StaticPressure(101325.0, 400.0))) == 6
    assert len(M.encode_mag2(M.MagneticFieldStrength2(0, (0.2, 0.0, 0.4)))) == 7


@pytest.mark.parametrize("mtype", [M.NAV, M.RAW_COMMAND, M.ESC_STATUS, M.NODE_STATUS,
                                   M.ARRAY_COMMAND, M.ACTUATOR_STATUS, M.RAW_IMU, M.MAG2,
                                   M.STATIC_PRESSURE, M.STATIC_TEMPERATURE])
def test_ids_and_signatures_are_the_standard_ones(mtype: M.MessageType) -> None:
    ref = dronecan.DATATYPES[(mtype.dtid, dronecan.dsdl.CompoundType.KIND_MESSAGE)]
    assert ref.full_name == mtype.name
    assert ref.get_data_type_signature() == mtype.signature
    assert ref.base_crc == mtype.base_crc


def test_crc_check_value() -> None:
    assert T.crc16(b"123456789") == 0x29B1  # CRC-16-CCITT-FALSE check value


def test_navigation_solution_is_13_classic_frames() -> None:
    # 702 bits -> 88 bytes + 2 CRC = 90 bytes at 7 per frame = 13 frames (a classic frame's
    # eighth byte is the DroneCAN tail byte).
    _, frames = T.to_frames(M.NAV, M.encode_nav(M.GlobalNavigationSolution(0, 0, 0, 0, 0)),
                            20, 0, 16)
    assert len(frames) == 13
    _, fd_frames = T.to_frames(M.NAV, M.encode_nav(M.GlobalNavigationSolution(0, 0, 0, 0, 0),
                                                   False), 20, 0, 16, fd=True)
    assert len(fd_frames) == 2


@settings(max_examples=500)
@given(nav_strategy, st.booleans())
def test_fast_navigation_codec_equals_the_generic_one(m: M.GlobalNavigationSolution,
                                                      tao: bool) -> None:
    # The struct-based fast path (the hot message) against the generic bit writer/reader, which
    # the tests above prove against the dronecan package; tao False is CAN FD framing (the
    # velocity_covariance keeps its 6-bit length, shifting the bits after it once more).
    data = M.encode_nav(m, tao)
    assert M.encode_nav_fast(m, tao) == data
    assert same_bits(ours_flat(M.decode_nav_fast(data, tao)), ours_flat(M.decode_nav(data, tao)))


@settings(max_examples=500)
@given(imu_strategy, st.booleans())
def test_fast_raw_imu_codec_equals_the_generic_one(m: M.RawImu, tao: bool) -> None:
    # RawIMU's struct fast path (classic CAN; CAN FD falls back to the generic code) against
    # the generic bit writer/reader the tests above prove against the dronecan package
    data = M.encode_raw_imu(m, tao)
    assert M.encode_raw_imu_fast(m, tao) == data
    assert same_bits(ours_flat(M.decode_raw_imu_fast(data, tao)),
                     ours_flat(M.decode_raw_imu(data, tao)))


@pytest.mark.parametrize("n", [0, 1, 46])
def test_short_raw_imu_payloads_raise_value_error(n: int) -> None:
    imu = M.RawImu(1, 0.005, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    data = M.encode_raw_imu(imu)[:n]
    for decode in (M.decode_raw_imu, M.decode_raw_imu_fast):
        with pytest.raises(ValueError):
            decode(data, True)


@pytest.mark.parametrize("tao", [True, False])
@pytest.mark.parametrize("n", [0, 1, 56, 57, 58, 87])
def test_short_navigation_payloads_raise_value_error(n: int, tao: bool) -> None:
    data = M.encode_nav(M.GlobalNavigationSolution(1, 2, 3, 4, 5), tao)[:n]
    for decode in (M.decode_nav, M.decode_nav_fast):
        with pytest.raises(ValueError):
            decode(data, tao)


@settings(max_examples=300)
@given(nav_strategy, st.integers(37, 63))
def test_fd_navigation_length_beyond_36_raises(m: M.GlobalNavigationSolution, n: int) -> None:
    # With CAN FD framing the velocity_covariance length is on the wire (6 bits, 0 ... 63);
    # more than the 36 the DSDL allows is a malformed transfer for both decoders.
    data = M.encode_nav(dataclasses.replace(m, velocity_covariance=()), tao=False)
    nbits = 8 * len(data)
    big = int.from_bytes(data, "big")
    # the 6-bit length sits right after linear_acceleration_body
    pos = 456 + 6 + 16 * len(m.pose_covariance) + 240
    big |= n << (nbits - pos - 6)
    bad = big.to_bytes(len(data), "big") + bytes(2 * n)
    for decode in (M.decode_nav, M.decode_nav_fast):
        with pytest.raises(ValueError):
            decode(bad, False)


@settings(max_examples=300)
@given(st.lists(st.integers(-20000, 20000), max_size=20))
def test_raw_command_fast_path_saturates_as_the_bit_writer(cmd: list[int]) -> None:
    # The tail-array fast path inlines BitWriter.int(c, 14): the same saturation to
    # -8192 ... 8191 and the same bytes, also for values out of range; decoding gives back
    # the saturated values.
    w = BitWriter()
    for c in cmd:
        w.int(c, 14)
    assert M.encode_raw_command(M.RawCommand(tuple(cmd))) == w.to_bytes()
    back = M.decode_raw_command(w.to_bytes())
    assert back.cmd == tuple(min(max(c, -8192), 8191) for c in cmd)
