/*
 * poseaug_proto: the device side of the poseaug wearable wire protocol (see ../../PROTOCOL.md).
 *
 * C99, no heap, no floating point, no libc beyond <stddef.h>/<stdint.h> (the compiler may emit
 * memcpy/memset for struct copies). Every function returns an int status (PA_OK or a negative
 * PA_ERR_*) and writes results through out-pointers. Message layouts, constants and the payload
 * pack/unpack functions come from poseaug_proto_gen.h, generated from ../../schema.toml.
 *
 * Typical device loop:
 *   pa_tx tx; pa_tx_init(&tx);                      // frame counter
 *   pa_rx rx; pa_rx_init(&rx);                      // incremental command decoder
 *   pa_encode_imu_sample(&tx, now_us, &sample, buf, sizeof buf, &n); uart_write(buf, n);
 *   for each received byte b:
 *       if (pa_rx_feed(&rx, b, &frame) == PA_FRAME_READY) { pa_parse_command(&frame, &cmd); ... }
 */
#ifndef POSEAUG_PROTO_H
#define POSEAUG_PROTO_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Status codes (PA_OK, PA_FRAME_READY, negative PA_ERR_*) come from schema.toml [status_codes] through
   poseaug_proto_gen.h; Python has the same table as poseaug_stream.stream.protocol.CStatus. */
#include "poseaug_proto_gen.h"

/* ---- CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, xorout 0; "123456789" -> 0x29B1 */
uint16_t pa_crc16_update(uint16_t crc, const uint8_t *data, size_t len);
uint16_t pa_crc16(const uint8_t *data, size_t len);

/* ---- COBS. Encoding writes no delimiter; encoded length <= len + len / 254 + 1. */
int pa_cobs_encode(const uint8_t *in, size_t len, uint8_t *out, size_t cap, size_t *out_len);
/* Decodes one COBS block (no 0x00 inside, delimiter excluded). In-place (out == in) is allowed. */
int pa_cobs_decode(const uint8_t *in, size_t len, uint8_t *out, size_t cap, size_t *out_len);

/* ---- Frames. A decoded frame: header (PA_HEADER_LEN) + payload + CRC (little-endian). */
typedef struct {
    uint8_t version;           /* major << 4 | minor */
    uint8_t msg_type;          /* pa_msg_type */
    uint16_t seq;
    uint32_t timestamp_us;
    const uint8_t *payload;    /* points into the decoder's buffer: valid until the next feed */
    uint16_t payload_len;
} pa_frame;

/* Builds header + payload + CRC, COBS-encodes it and appends the 0x00 delimiter.
   Needs cap >= payload_len + PA_HEADER_LEN + PA_CRC_LEN + 2 (at most PA_MAX_WIRE_LEN). */
int pa_frame_encode(uint8_t msg_type, uint16_t seq, uint32_t timestamp_us, const uint8_t *payload,
                    size_t payload_len, uint8_t *out, size_t cap, size_t *out_len);
/* The same with an explicit version byte: only for forward-compatibility test vectors. */
int pa_frame_encode_version(uint8_t version, uint8_t msg_type, uint16_t seq, uint32_t timestamp_us,
                            const uint8_t *payload, size_t payload_len, uint8_t *out, size_t cap, size_t *out_len);
/* Checks length, CRC and major version of a decoded (un-COBSed) frame and fills *out. */
int pa_frame_parse(const uint8_t *raw, size_t len, pa_frame *out);

/* Sender state: the per-sender sequence counter (+1 per frame of any type, wraps at 65536). */
typedef struct {
    uint16_t seq;
} pa_tx;
void pa_tx_init(pa_tx *tx);
/* Encodes one frame with the next sequence number; the counter advances only on success. */
int pa_tx_frame(pa_tx *tx, uint8_t msg_type, uint32_t timestamp_us, const uint8_t *payload, size_t payload_len,
                uint8_t *out, size_t cap, size_t *out_len);
int pa_encode_imu_sample(pa_tx *tx, uint32_t timestamp_us, const pa_imu_sample_msg *m, uint8_t *out, size_t cap,
                         size_t *out_len);
int pa_encode_device_info(pa_tx *tx, uint32_t timestamp_us, const pa_device_info_msg *m, uint8_t *out, size_t cap,
                          size_t *out_len);
int pa_encode_status(pa_tx *tx, uint32_t timestamp_us, const pa_status_msg *m, uint8_t *out, size_t cap,
                     size_t *out_len);
int pa_encode_ack(pa_tx *tx, uint32_t timestamp_us, const pa_ack_msg *m, uint8_t *out, size_t cap, size_t *out_len);

/* ---- Incremental decoder: one byte at a time, O(1) work per byte, fixed buffer, never blocks.
   COBS is decoded on the fly; garbage is dropped at the next 0x00, so it resynchronises there. */
typedef struct {
    uint8_t buf[PA_MAX_FRAME_LEN];
    uint16_t len;              /* decoded bytes so far */
    uint8_t code;              /* current COBS block code (0 = expecting a code byte) */
    uint8_t remaining;         /* data bytes left in the current block */
    uint8_t discarding;        /* 1 = drop bytes until the next delimiter */
    uint16_t frames_ok;        /* counters saturate at 65535 */
    uint16_t crc_errors;
    uint16_t framing_errors;   /* COBS or length errors */
    uint16_t version_errors;
} pa_rx;
void pa_rx_init(pa_rx *rx);
/* Returns PA_OK (need more bytes), PA_FRAME_READY (*out valid until the next call) or a
   negative PA_ERR_* when a frame was dropped at this delimiter (already counted in *rx). */
int pa_rx_feed(pa_rx *rx, uint8_t byte, pa_frame *out);

/* ---- Commands (host -> device) */
typedef struct {
    uint8_t msg_type;          /* PA_MSG_CMD_* */
    uint16_t seq;              /* to echo in the ack */
    uint16_t rate_hz;          /* cmd_set_rate */
    uint16_t duration_ms;      /* cmd_identify */
} pa_command;
/* PA_ERR_TYPE for a non-command frame (answer with PA_ACK_UNKNOWN_COMMAND), PA_ERR_MALFORMED
   for a short payload (answer with PA_ACK_BAD_LENGTH). cmd->msg_type and seq are always set. */
int pa_parse_command(const pa_frame *f, pa_command *cmd);
/* Host side (used by tests and tools): encode a command frame. */
int pa_encode_command(pa_tx *tx, uint32_t timestamp_us, const pa_command *cmd, uint8_t *out, size_t cap,
                      size_t *out_len);

/* ---- HID transport: 64-byte reports, byte 0 = n (0..63) stream bytes in 1..n, rest zero.
   Fills one report from wire[*offset..len) and advances *offset; returns n (>= 0) or PA_ERR_ARG.
   Call until *offset == len (a 146-byte frame takes 3 reports: 63 + 63 + 20). */
int pa_hid_next_report(const uint8_t *wire, size_t len, size_t *offset, uint8_t report[PA_HID_REPORT_LEN]);

/* Fixed-point helpers for integer-only devices: BNO08x Q8 m/s^2 -> wire acc, saturating. */
int16_t pa_acc_from_q8(int16_t q8_m_s2);
int16_t pa_saturate_i16(int32_t v);

#ifdef __cplusplus
}
#endif

#endif /* POSEAUG_PROTO_H */
