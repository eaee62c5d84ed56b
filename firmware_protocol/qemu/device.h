/*
 * The wearable's protocol behaviour, board-independent: it sees bytes from the host, the
 * device clock, and writes whole frames into an output queue that the board drains to the UART.
 *
 *   boots idle (device_info once, then a status heartbeat every second);
 *   answers every command frame with an ack (PROTOCOL.md 3.4): start, stop, set_rate
 *   (bad_argument for 0 or more than DEVICE_MAX_RATE_HZ), identify (LED on for duration_ms),
 *   get_info (ack, then device_info); unknown types get unknown_command, short payloads
 *   bad_length; frames with a bad CRC are not answered and count in status.rx_crc_errors;
 *   streams imu_sample frames from the motion table while started, looped, at the current rate,
 *   stamped with the sample's scheduled time on the device clock.
 *
 * Every frame uses the library's sequence counter, also frames the queue had no room for
 * (counted in status.tx_dropped), so the host sees those as drops. Counters for the log:
 * frames_sent and imu_sent are frames that went into the output queue.
 */
#ifndef POSEAUG_QEMU_DEVICE_H
#define POSEAUG_QEMU_DEVICE_H

#include <stdint.h>

#include "poseaug_proto.h"
#include "txqueue.h"

#define DEVICE_MAX_RATE_HZ 200u        /* a BNO08x rotation vector at six sensors on one I2C mux */
#define DEVICE_STATUS_PERIOD_US 1000000u /* "status: heartbeat, about once per second" */
#define DEVICE_ID 0x554D4551u          /* "QEMU" */
#define DEVICE_FW_MAJOR 0u
#define DEVICE_FW_MINOR 1u
#define DEVICE_FW_PATCH 0u

typedef struct {
    /* Test fault, off (0) on an honest device: the first N command frames are ignored as if the
       line had lost them (no effect, no ack), to exercise the host's resends. */
    uint32_t drop_commands;
} device_options;

typedef struct {
    void (*log)(const char *line); /* one line per event, may be NULL */
    void (*led)(int on);           /* the identify LED, may be NULL */
} device_io;

typedef struct {
    device_io io;
    pa_tx tx;
    pa_rx rx;
    txqueue out;
    uint8_t wire[PA_MAX_WIRE_LEN];
    uint8_t streaming;
    uint8_t identifying;
    uint16_t rate_hz;
    uint32_t next_sample_us;   /* scheduled time of the next sample */
    uint32_t phase;            /* Bresenham remainder of 1e6 / rate_hz, in 1/rate_hz us */
    uint32_t last_sample_us;
    uint32_t samples_since_start;
    uint32_t table_row;
    uint32_t next_status_us;
    uint32_t uptime_s;
    uint32_t identify_until_us;
    uint32_t drop_left;
    /* counters */
    uint32_t frames_sent, imu_sent, tx_dropped, commands, commands_dropped;
} device;

void device_init(device *d, const device_options *opt, const device_io *io, uint32_t now_us);
void device_on_byte(device *d, uint8_t byte, uint32_t now_us);
/* Due samples (at most a few per call, so host bytes are not starved), heartbeat, LED. */
void device_tick(device *d, uint32_t now_us);

#endif /* POSEAUG_QEMU_DEVICE_H */
