"""Navdata options: their ids, names and SDK field layouts, and the option record. Pure.

Each option is `{u16 id, u16 size, payload}`, the size counting the 4-byte header. The
layouts follow the SDK's navdata_common.h and were checked field by field against a
real capture (it rebuilds from its decoded fields byte for byte).
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
from dataclasses import dataclass

from sketchpilot.errors import MalformedPacket

OPTION_HEADER_SIZE = 4
CHECKSUM_TAG = 0xFFFF


class NavdataError(MalformedPacket):
    """A navdata datagram that does not follow the protocol (bad magic, size, checksum)."""


# Option names by id, and their field layouts (SDK navdata_common.h, checked against
# the sizes of a real capture). Each field is "name:count+struct code"; a count above 1
# decodes to a tuple. Options may grow at the end in later firmware, so a payload longer
# than its layout is accepted and the extra bytes ignored.
_LAYOUTS: dict[int, tuple[str, str]] = {
    0: (
        "demo",
        "ctrl_state:I vbat_flying_percentage:I theta:f phi:f psi:f altitude:i vx:f vy:f vz:f "
        "num_frames:I detection_camera_rot:9f detection_camera_trans:3f "
        "detection_tag_index:I detection_camera_type:I drone_camera_rot:9f "
        "drone_camera_trans:3f",
    ),
    1: ("time", "time:I"),
    2: (
        "raw_measures",
        "raw_accs:3H raw_gyros:3h raw_gyros_110:2h vbat_raw:I us_debut_echo:H us_fin_echo:H "
        "us_association_echo:H us_distance_echo:H us_courbe_temps:H us_courbe_valeur:H "
        "us_courbe_ref:H flag_echo_ini:H nb_echo:H sum_echo:I alt_temp_raw:i gradient:h",
    ),
    3: (
        "phys_measures",
        "accs_temp:f gyro_temp:H phys_accs:3f phys_gyros:3f alim3v3:I vref_epson:I vref_idg:I",
    ),
    4: ("gyros_offsets", "offset_g:3f"),
    5: ("euler_angles", "theta_a:f phi_a:f"),
    6: (
        "references",
        "ref_theta:i ref_phi:i ref_theta_i:i ref_phi_i:i ref_pitch:i ref_roll:i ref_yaw:i "
        "ref_psi:i vx_ref:f vy_ref:f theta_mod:f phi_mod:f k_v_x:f k_v_y:f k_mode:I "
        "ui_time:f ui_theta:f ui_phi:f ui_psi:f ui_psi_accuracy:f ui_seq:i",
    ),
    7: ("trims", "angular_rates_trim_r:f euler_angles_trim_theta:f euler_angles_trim_phi:f"),
    8: ("rc_references", "rc_ref_pitch:i rc_ref_roll:i rc_ref_yaw:i rc_ref_gaz:i rc_ref_ag:i"),
    9: (
        "pwm",
        "motor:4B sat_motor:4B gaz_feed_forward:f gaz_altitude:f altitude_integral:f vz_ref:f "
        "u_pitch:i u_roll:i u_yaw:i yaw_u_i:f u_pitch_planif:i u_roll_planif:i "
        "u_yaw_planif:i u_gaz_planif:f current_motor:4H altitude_prop:f altitude_der:f",
    ),
    10: (
        "altitude",
        "altitude_vision:i altitude_vz:f altitude_ref:i altitude_raw:i obs_acc_z:f obs_alt:f "
        "obs_x:3f obs_state:I est_vb:2f est_state:I",
    ),
    11: ("vision_raw", "vision_tx_raw:f vision_ty_raw:f vision_tz_raw:f"),
    12: ("vision_of", "of_dx:5f of_dy:5f"),
    13: (
        "vision",
        "vision_state:I vision_misc:i vision_phi_trim:f vision_phi_ref_prop:f "
        "vision_theta_trim:f vision_theta_ref_prop:f new_raw_picture:i theta_capture:f "
        "phi_capture:f psi_capture:f altitude_capture:i time_capture:I body_v:3f "
        "delta_phi:f delta_theta:f delta_psi:f gold_defined:I gold_reset:I gold_x:f gold_y:f",
    ),
    14: (
        "vision_perf",
        "time_szo:f time_corners:f time_compute:f time_tracking:f time_trans:f time_update:f "
        "time_custom:20f",
    ),
    15: ("trackers_send", "locked:30i point:60i"),
    16: (
        "vision_detect",
        "nb_detected:I type:4I xc:4I yc:4I width:4I height:4I dist:4I orientation_angle:4f "
        "rotation:36f translation:12f camera_source:4I",
    ),
    17: ("watchdog", "watchdog:I"),
    18: ("adc_data_frame", "version:I data_frame:32B"),
    19: (
        "video_stream",
        "quant:B frame_size:I frame_number:I atcmd_ref_seq:I atcmd_mean_ref_gap:I "
        "atcmd_var_ref_gap:f atcmd_ref_quality:I out_bitrate:I desired_bitrate:I data:5i "
        "tcp_queue_level:I fifo_queue_level:I",
    ),
    20: ("games", "double_tap_counter:I finish_line_counter:I"),
    21: ("pressure_raw", "up:i ut:h temperature:i pressure:i"),
    22: (
        "magneto",
        "mx:h my:h mz:h magneto_raw:3f magneto_rectified:3f magneto_offset:3f "
        "heading_unwrapped:f heading_gyro_unwrapped:f heading_fusion_unwrapped:f "
        "magneto_calibration_ok:B magneto_state:I magneto_radius:f error_mean:f error_var:f",
    ),
    23: (
        "wind_speed",
        "wind_speed:f wind_angle:f wind_compensation_theta:f wind_compensation_phi:f "
        "state_x:6f magneto_debug:3f",
    ),
    24: (
        # The SDK's bool_t is 32 bits wide: the three flags and the pair at the end are u32.
        "kalman_pressure",
        "offset_pressure:f est_z:f est_zdot:f est_bias_pwm:f est_biais_pression:f "
        "offset_us:f prediction_us:f cov_alt:f cov_pwm:f cov_vitesse:f effet_sol:I "
        "somme_inno:f rejet_us:I u_multisinus:f gaz_altitude:f flag_multisinus:I "
        "flag_multisinus_debut:I",
    ),
    25: (
        "hdvideo_stream",
        "hdvideo_state:I storage_fifo_nb_packets:I storage_fifo_size:I usbkey_size:I "
        "usbkey_freespace:I frame_number:I usbkey_remaining_time:I",
    ),
    # S1 declares link_quality as u32; node-ar-drone reads a float. Expose the raw u32.
    26: ("wifi", "link_quality:I"),
}

# Option 27 is zimmu_3000 (12 bytes) in the public SDK and a 216-byte GPS block on
# firmware 2.4+ with the GPS fitted: the size decides which.
_ZIMMU_LAYOUT = ("zimmu_3000", "vzimmu_lsb:i vzfind:f")
_GPS_LAYOUT = (
    "gps",
    "latitude:d longitude:d elevation:d hdop:d data_available:i zero_validated:i "
    "wpt_validated:i lat0:d lon0:d lat_fuse:d lon_fuse:d gps_state:I x_traj:f x_ref:f "
    "y_traj:f y_ref:f theta_p:f phi_p:f theta_i:f phi_i:f theta_d:f phi_d:f vdop:d pdop:d "
    "speed:f last_frame_timestamp:I degree:f degree_mag:f ehpe:f ehve:f c_n0:f "
    "nb_satellites:I channels:24B gps_plugged:i ephemeris_status:I vx_traj:f vy_traj:f "
    "firmware_status:I",
)

FieldValue = int | float | tuple[int | float, ...]


@dataclass(frozen=True, slots=True)
class _Layout:
    name: str
    struct: struct.Struct
    fields: tuple[tuple[str, int], ...]  # (name, count)


def _compile(name: str, spec: str) -> _Layout:
    fmt = "<"
    fields: list[tuple[str, int]] = []
    for item in spec.split():
        field, code = item.split(":")
        count = int(code[:-1]) if len(code) > 1 else 1
        fmt += code
        fields.append((field, count))
    return _Layout(name, struct.Struct(fmt), tuple(fields))


_COMPILED = {tag: _compile(*layout) for tag, layout in _LAYOUTS.items()}
_ZIMMU = _compile(*_ZIMMU_LAYOUT)
_GPS = _compile(*_GPS_LAYOUT)


def _layout_for(tag: int, payload_size: int) -> _Layout | None:
    if tag == 27:
        return _GPS if payload_size >= _GPS.struct.size else _ZIMMU
    return _COMPILED.get(tag)


def payload_struct(tag: int) -> struct.Struct:
    """The struct of an option's payload by its SDK layout (the SDK's one for id 27).

    Raises:
        ValueError: an id with no known layout.
    """
    layout = _COMPILED.get(tag)
    if layout is None:
        raise ValueError(f"navdata option id {tag} has no known layout")
    return layout.struct


def option_name(tag: int) -> str:
    """The SDK name of an option id, or "unknown_<id>"."""
    if tag == CHECKSUM_TAG:
        return "checksum"
    if tag == 27:
        return "zimmu_3000/gps"
    layout = _COMPILED.get(tag)
    return layout.name if layout else f"unknown_{tag}"


def split_time_s(raw: int) -> float:
    """The drone's packed time (top 11 bits seconds, low 21 bits microseconds) in seconds."""
    return (raw >> 21) + (raw & 0x1FFFFF) / 1e6


@dataclass(frozen=True, slots=True)
class OptionFields:
    """The decoded fields of one option, by their SDK names, in wire order.

    A read-only record for diagnostics and full-mode navdata: the fields sketchpilot
    flies on are typed (`Demo`); the rest of the 28 options have too many fields to
    be worth a class each.
    """

    name: str
    items: tuple[tuple[str, FieldValue], ...]

    def __getitem__(self, field: str) -> FieldValue:
        for key, value in self.items:
            if key == field:
                return value
        raise KeyError(f"option {self.name} has no field {field!r}")

    def names(self) -> tuple[str, ...]:
        return tuple(key for key, _ in self.items)


@dataclass(frozen=True, slots=True)
class NavdataOption:
    """One option as received: id, and its payload (the bytes after the 4-byte header)."""

    tag: int
    payload: bytes

    @property
    def name(self) -> str:
        if self.tag == 27:
            return _layout_for(27, len(self.payload)).name  # type: ignore[union-attr]
        return option_name(self.tag)

    @property
    def size(self) -> int:
        return len(self.payload) + OPTION_HEADER_SIZE

    def fields(self) -> OptionFields:
        """Decode the payload by the SDK layout of its id.

        Raises:
            NavdataError: the id is unknown, or the payload is shorter than its layout.
        """
        layout = _layout_for(self.tag, len(self.payload))
        if layout is None:
            raise NavdataError(f"navdata option id {self.tag} has no known layout")
        if len(self.payload) < layout.struct.size:
            raise NavdataError(
                f"navdata option {layout.name} has {len(self.payload)} payload bytes, "
                f"its layout needs {layout.struct.size}"
            )
        values = layout.struct.unpack_from(self.payload)
        items: list[tuple[str, FieldValue]] = []
        pos = 0
        for field, count in layout.fields:
            if count == 1:
                items.append((field, values[pos]))
            else:
                items.append((field, tuple(values[pos : pos + count])))
            pos += count
        return OptionFields(layout.name, tuple(items))

    @classmethod
    def from_fields(
        cls, tag: int, values: Mapping[str, FieldValue] | None = None, *, gps: bool = False
    ) -> NavdataOption:
        """An option with its SDK layout, the named fields set and every other field 0.

        gps: for id 27, the 216-byte GPS layout instead of the SDK's zimmu_3000.

        Raises:
            ValueError: an unknown id or field name, or a value that does not fit.
        """
        layout = _GPS if tag == 27 and gps else _layout_for(tag, 0)
        if layout is None:
            raise ValueError(f"navdata option id {tag} has no known layout")
        given = dict(values or {})
        flat: list[int | float] = []
        for field, count in layout.fields:
            value = given.pop(field, None)
            if value is None:
                items: tuple[int | float, ...] = (0,) * count
            else:
                items = value if isinstance(value, tuple) else (value,)
            if len(items) != count:
                raise ValueError(f"{layout.name}.{field} takes {count} values, got {len(items)}")
            flat.extend(items)
        if given:
            raise ValueError(f"option {layout.name} has no fields {sorted(given)}")
        try:
            payload = layout.struct.pack(*flat)
        except struct.error as exc:
            raise ValueError(f"option {layout.name}: {exc}") from None
        return cls(tag, payload)
