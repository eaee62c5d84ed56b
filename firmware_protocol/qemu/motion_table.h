/*
 * The motion table in flash: a few seconds of six-sensor IMU samples in wire fixed point,
 * played in a loop while the device streams. Its contents are GENERATED AT BUILD TIME by
 * make_motion_table.py (virtual IMUs of a generated walk, quantised by the host encoder's own
 * quantize_imu) into motion_table.c in the build folder; nothing generated is committed.
 */
#ifndef POSEAUG_QEMU_MOTION_TABLE_H
#define POSEAUG_QEMU_MOTION_TABLE_H

#include <stdint.h>

typedef struct {
    uint8_t status;        /* per-sensor status bits (PROTOCOL.md section 4) */
    int16_t quat_wxyz[4];  /* Q14, sensor-to-inertial, w first */
    int16_t acc_m_s2[3];   /* 200 LSB per m/s^2, sensor-frame specific force, gravity included */
    int16_t gyro_rad_s[3]; /* 512 LSB per rad/s, sensor frame */
} motion_sensor_rec;

extern const uint16_t motion_rate_hz;       /* the rate the table was sampled at (the boot rate) */
extern const uint32_t motion_samples;       /* rows */
extern const uint8_t motion_sensor_count;   /* records per row */
extern const uint8_t motion_has_gyro;
extern const uint8_t motion_site_ids[];     /* [motion_sensor_count], sample order */
extern const motion_sensor_rec motion_table[]; /* [motion_samples * motion_sensor_count], row-major */

#endif /* POSEAUG_QEMU_MOTION_TABLE_H */
