/* Unit tests of the C library (run by ctest). Expected bytes were derived independently
   (Python binascii.crc_hqx and the COBS examples of Cheshire & Baker 1999 / Wikipedia). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "poseaug_proto.h"

static int failures = 0;
static int checks = 0;

#define CHECK(cond)                                                                 \
    do {                                                                            \
        checks++;                                                                   \
        if (!(cond)) {                                                              \
            failures++;                                                             \
            fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
        }                                                                           \
    } while (0)
#define CHECK_EQ(a, b)                                                                                   \
    do {                                                                                                 \
        long long a_ = (long long)(a), b_ = (long long)(b);                                              \
        checks++;                                                                                        \
        if (a_ != b_) {                                                                                  \
            failures++;                                                                                  \
            fprintf(stderr, "%s:%d: %s == %lld, expected %s == %lld\n", __FILE__, __LINE__, #a, a_, #b, b_); \
        }                                                                                                \
    } while (0)

static uint32_t lcg_state = 12345u;
static uint32_t lcg(void)
{
    lcg_state = lcg_state * 1103515245u + 12345u;
    return (lcg_state >> 16) & 0x7FFFu;
}

static uint16_t crc_bitwise(const uint8_t *d, size_t n)
{
    uint16_t crc = 0xFFFF;
    size_t i;
    int b;
    for (i = 0; i < n; i++) {
        crc ^= (uint16_t)(d[i] << 8);
        for (b = 0; b < 8; b++) crc = (uint16_t)((crc & 0x8000) ? (crc << 1) ^ 0x1021 : (crc << 1));
    }
    return crc;
}

static void test_crc(void)
{
    const uint8_t check[] = "123456789";
    uint8_t buf[300];
    size_t i;
    CHECK_EQ(pa_crc16(check, 9), 0x29B1);
    CHECK_EQ(PA_CRC_CHECK, 0x29B1);
    CHECK_EQ(pa_crc16(check, 0), 0xFFFF);
    /* incremental == one shot */
    CHECK_EQ(pa_crc16_update(pa_crc16(check, 4), check + 4, 5), 0x29B1);
    for (i = 0; i < sizeof buf; i++) buf[i] = (uint8_t)lcg();
    for (i = 0; i < sizeof buf; i += 37) CHECK_EQ(pa_crc16(buf, i), crc_bitwise(buf, i));
}

static int cobs_case(const uint8_t *in, size_t n, const uint8_t *expect, size_t en)
{
    uint8_t enc[600], dec[600];
    size_t elen = 0, dlen = 0;
    int ok = pa_cobs_encode(in, n, enc, sizeof enc, &elen) == PA_OK && elen == en && memcmp(enc, expect, en) == 0 &&
             pa_cobs_decode(enc, elen, dec, sizeof dec, &dlen) == PA_OK && dlen == n && memcmp(dec, in, n) == 0;
    return ok;
}

static void test_cobs(void)
{
    uint8_t in[600], enc[700], dec[700], exp[700];
    size_t i, n, elen, dlen, trial;
    {
        const uint8_t a[] = {0x00}, ea[] = {0x01, 0x01};
        const uint8_t b[] = {0x00, 0x00}, eb[] = {0x01, 0x01, 0x01};
        const uint8_t c[] = {0x00, 0x11, 0x00}, ec[] = {0x01, 0x02, 0x11, 0x01};
        const uint8_t d[] = {0x11, 0x22, 0x00, 0x33}, ed[] = {0x03, 0x11, 0x22, 0x02, 0x33};
        const uint8_t e[] = {0x11, 0x22, 0x33, 0x44}, ee[] = {0x05, 0x11, 0x22, 0x33, 0x44};
        const uint8_t f[] = {0x11, 0x00, 0x00, 0x00}, ef[] = {0x02, 0x11, 0x01, 0x01, 0x01};
        const uint8_t eempty[] = {0x01};
        CHECK(cobs_case(a, 1, ea, 2));
        CHECK(cobs_case(b, 2, eb, 3));
        CHECK(cobs_case(c, 3, ec, 4));
        CHECK(cobs_case(d, 4, ed, 5));
        CHECK(cobs_case(e, 4, ee, 5));
        CHECK(cobs_case(f, 4, ef, 5));
        CHECK(cobs_case(in, 0, eempty, 1));
    }
    /* 01..FE (254 bytes) -> FF 01..FE: a full final block has no trailing code */
    for (i = 0; i < 254; i++) in[i] = (uint8_t)(i + 1);
    exp[0] = 0xFF;
    memcpy(exp + 1, in, 254);
    CHECK(cobs_case(in, 254, exp, 255));
    /* 00 01..FE (255 bytes) -> 01 FF 01..FE */
    in[0] = 0;
    for (i = 1; i < 255; i++) in[i] = (uint8_t)i;
    exp[0] = 0x01;
    exp[1] = 0xFF;
    memcpy(exp + 2, in + 1, 254);
    CHECK(cobs_case(in, 255, exp, 256));
    /* 01..FF (255 bytes) -> FF 01..FE 02 FF */
    for (i = 0; i < 255; i++) in[i] = (uint8_t)(i + 1);
    exp[0] = 0xFF;
    memcpy(exp + 1, in, 254);
    exp[255] = 0x02;
    exp[256] = 0xFF;
    CHECK(cobs_case(in, 255, exp, 257));
    /* random round trips with many zeros, including in-place decoding; no 0x00 in the output */
    for (trial = 0; trial < 400; trial++) {
        n = lcg() % 600;
        for (i = 0; i < n; i++) in[i] = (lcg() % 3 == 0) ? 0 : (uint8_t)lcg();
        CHECK(pa_cobs_encode(in, n, enc, sizeof enc, &elen) == PA_OK);
        CHECK(elen <= n + n / 254 + 1);
        CHECK(memchr(enc, 0, elen) == NULL);
        if (n <= 254) CHECK_EQ(elen, n + 1);
        CHECK(pa_cobs_decode(enc, elen, enc, elen, &dlen) == PA_OK); /* in place */
        CHECK(dlen == n && memcmp(enc, in, n) == 0);
    }
    /* invalid input */
    {
        const uint8_t zero_code[] = {0x00, 0x11}, overrun[] = {0x05, 0x11, 0x22}, zero_data[] = {0x03, 0x00, 0x11};
        CHECK_EQ(pa_cobs_decode(zero_code, 2, dec, sizeof dec, &dlen), PA_ERR_COBS);
        CHECK_EQ(pa_cobs_decode(overrun, 3, dec, sizeof dec, &dlen), PA_ERR_COBS);
        CHECK_EQ(pa_cobs_decode(zero_data, 3, dec, sizeof dec, &dlen), PA_ERR_COBS);
        CHECK_EQ(pa_cobs_encode(in, 10, enc, 5, &elen), PA_ERR_NOSPACE);
        CHECK_EQ(pa_cobs_decode(exp, 257, dec, 10, &dlen), PA_ERR_NOSPACE);
        CHECK_EQ(pa_cobs_encode(NULL, 3, enc, sizeof enc, &elen), PA_ERR_ARG);
    }
}

static void test_frame_bytes(void)
{
    /* cmd_start, seq 0x0102, t = 0x03040506 us: CRC 0x2A2E (binascii.crc_hqx(raw, 0xFFFF)) */
    const uint8_t expect[] = {0x0B, 0x10, 0x10, 0x02, 0x01, 0x06, 0x05, 0x04, 0x03, 0x2E, 0x2A, 0x00};
    /* ack(acked_type=0x10, ok, acked_seq=0x1234), seq 0, t 0 */
    const uint8_t expect_ack[] = {0x03, 0x10, 0x04, 0x01, 0x01, 0x01, 0x01, 0x01, 0x02,
                                  0x10, 0x05, 0x34, 0x12, 0x6B, 0x02, 0x00};
    uint8_t out[PA_MAX_WIRE_LEN], raw[PA_MAX_WIRE_LEN];
    size_t n = 0, rn = 0;
    pa_frame f;
    pa_tx tx;
    pa_ack_msg ack = {PA_MSG_CMD_START, PA_ACK_OK, 0x1234};
    CHECK_EQ(pa_frame_encode(PA_MSG_CMD_START, 0x0102, 0x03040506u, NULL, 0, out, sizeof out, &n), PA_OK);
    CHECK_EQ(n, sizeof expect);
    CHECK(memcmp(out, expect, sizeof expect) == 0);
    pa_tx_init(&tx);
    CHECK_EQ(pa_encode_ack(&tx, 0, &ack, out, sizeof out, &n), PA_OK);
    CHECK_EQ(n, sizeof expect_ack);
    CHECK(memcmp(out, expect_ack, sizeof expect_ack) == 0);
    CHECK_EQ(tx.seq, 1);
    /* parse back */
    CHECK_EQ(pa_cobs_decode(out, n - 1, raw, sizeof raw, &rn), PA_OK);
    CHECK_EQ(rn, 14);
    CHECK_EQ(pa_frame_parse(raw, rn, &f), PA_OK);
    CHECK_EQ(f.msg_type, PA_MSG_ACK);
    CHECK_EQ(f.payload_len, 4);
    raw[9] ^= 0x01;
    CHECK_EQ(pa_frame_parse(raw, rn, &f), PA_ERR_CRC);
    raw[9] ^= 0x01;
    CHECK_EQ(pa_frame_parse(raw, 9, &f), PA_ERR_LENGTH);
    /* sequence counter wraps */
    tx.seq = 0xFFFF;
    CHECK_EQ(pa_encode_ack(&tx, 0, &ack, out, sizeof out, &n), PA_OK);
    CHECK_EQ(tx.seq, 0);
    /* no space: counter does not advance */
    CHECK_EQ(pa_encode_ack(&tx, 0, &ack, out, 8, &n), PA_ERR_NOSPACE);
    CHECK_EQ(tx.seq, 0);
    CHECK_EQ(pa_frame_encode(0x7E, 0, 0, raw, PA_MAX_PAYLOAD_LEN + 1, out, sizeof out, &n), PA_ERR_LENGTH);
    CHECK_EQ(pa_frame_encode(0x7E, 0, 0, raw, PA_MAX_PAYLOAD_LEN, out, sizeof out, &n), PA_OK);
    CHECK_EQ(n, PA_MAX_WIRE_LEN);
}

static void fill_sample(pa_imu_sample_msg *m, uint8_t count, uint8_t flags)
{
    uint8_t i, k;
    memset(m, 0, sizeof *m);
    m->sensor_count = count;
    m->flags = flags;
    for (i = 0; i < count; i++) {
        m->sensors[i].site_id = i;
        m->sensors[i].status = (uint8_t)(PA_SENSOR_VALID | (3u << PA_SENSOR_ACCURACY_SHIFT));
        for (k = 0; k < 4; k++) m->sensors[i].quat_wxyz[k] = (int16_t)((int32_t)lcg() - 16384);
        for (k = 0; k < 3; k++) m->sensors[i].acc_m_s2[k] = (int16_t)((int32_t)lcg() * 2 - 32768);
        if (flags & PA_IMU_FLAG_HAS_GYRO)
            for (k = 0; k < 3; k++) m->sensors[i].gyro_rad_s[k] = (int16_t)((int32_t)lcg() - 20000);
    }
}

static void test_imu_sample(void)
{
    pa_imu_sample_msg m, back;
    uint8_t payload[PA_MAX_PAYLOAD_LEN], wire[PA_MAX_WIRE_LEN], raw[PA_MAX_FRAME_LEN];
    size_t n = 0, wn = 0, rn = 0;
    pa_tx tx;
    pa_frame f;
    fill_sample(&m, 6, PA_IMU_FLAG_HAS_GYRO);
    m.sensors[0].quat_wxyz[0] = 32767;
    m.sensors[0].quat_wxyz[1] = -32768;
    CHECK_EQ(pa_pack_imu_sample(&m, payload, sizeof payload, &n), PA_OK);
    CHECK_EQ(n, 2 + 6 * 22); /* 134 */
    CHECK_EQ(payload[2 + 22 + 0], 1); /* second record starts with its site id */
    memset(&back, 0, sizeof back);
    CHECK_EQ(pa_unpack_imu_sample(payload, n, &back), PA_OK);
    CHECK(memcmp(&m, &back, sizeof m) == 0);
    CHECK_EQ(pa_unpack_imu_sample(payload, n - 1, &back), PA_ERR_MALFORMED);
    CHECK_EQ(pa_unpack_imu_sample(payload, n + 7, &back), PA_OK); /* newer minor: trailing bytes ignored */
    pa_tx_init(&tx);
    CHECK_EQ(pa_encode_imu_sample(&tx, 1000, &m, wire, sizeof wire, &wn), PA_OK);
    CHECK_EQ(wn, 146); /* 8 header + 134 payload + 2 CRC + 1 COBS + 1 delimiter */
    CHECK_EQ(pa_cobs_decode(wire, wn - 1, raw, sizeof raw, &rn), PA_OK);
    CHECK_EQ(pa_frame_parse(raw, rn, &f), PA_OK);
    CHECK_EQ(f.timestamp_us, 1000);
    memset(&back, 0, sizeof back);
    CHECK_EQ(pa_unpack_imu_sample(f.payload, f.payload_len, &back), PA_OK);
    CHECK(memcmp(&m, &back, sizeof m) == 0);
    /* without gyro: 16-byte records, gyro unpacked as zero */
    fill_sample(&m, 6, 0);
    CHECK_EQ(pa_pack_imu_sample(&m, payload, sizeof payload, &n), PA_OK);
    CHECK_EQ(n, 2 + 6 * 16);
    memset(&back, 0, sizeof back);
    CHECK_EQ(pa_unpack_imu_sample(payload, n, &back), PA_OK);
    CHECK(memcmp(&m, &back, sizeof m) == 0);
    /* limits */
    fill_sample(&m, 8, PA_IMU_FLAG_HAS_GYRO);
    CHECK_EQ(pa_encode_imu_sample(&tx, 0, &m, wire, sizeof wire, &wn), PA_OK);
    CHECK_EQ(wn, 8 + 2 + 8 * 22 + 2 + 2); /* 190: the largest imu frame */
    m.sensor_count = 9;
    CHECK_EQ(pa_pack_imu_sample(&m, payload, sizeof payload, &n), PA_ERR_ARG);
    payload[0] = 9;
    CHECK_EQ(pa_unpack_imu_sample(payload, sizeof payload, &back), PA_ERR_MALFORMED);
    /* the schema's range 1..max_sensors: a sample of no sensor is malformed, and is never packed */
    m.sensor_count = 0;
    CHECK_EQ(pa_pack_imu_sample(&m, payload, sizeof payload, &n), PA_ERR_ARG);
    payload[0] = 0;
    payload[1] = 0;
    CHECK_EQ(pa_unpack_imu_sample(payload, 2, &back), PA_ERR_MALFORMED);
    CHECK_EQ(pa_unpack_imu_sample(payload, sizeof payload, &back), PA_ERR_MALFORMED);
    payload[0] = 1;
    CHECK_EQ(pa_unpack_imu_sample(payload, 2 + 16, &back), PA_OK);
    fill_sample(&m, 6, PA_IMU_FLAG_HAS_GYRO);
    CHECK_EQ(pa_pack_imu_sample(&m, payload, 133, &n), PA_ERR_NOSPACE);
}

static void test_other_messages(void)
{
    pa_device_info_msg di, di2;
    pa_status_msg st, st2;
    uint8_t p[PA_MAX_PAYLOAD_LEN];
    size_t n = 0;
    uint8_t i;
    memset(&di, 0, sizeof di);
    di.fw_major = 1;
    di.fw_minor = 2;
    di.fw_patch = 3;
    di.sensor_count = 6;
    di.sample_rate_hz = 60;
    di.max_rate_hz = 400;
    di.acc_range_g = 16;
    di.flags = PA_DEVICE_FLAG_HAS_GYRO;
    di.gyro_range_dps = 2000;
    di.device_id = 0xC0FFEE42u;
    for (i = 0; i < 6; i++) di.site_ids[i] = i;
    CHECK_EQ(pa_pack_device_info(&di, p, sizeof p, &n), PA_OK);
    CHECK_EQ(n, 22);
    CHECK_EQ(p[12], 0x42);
    CHECK_EQ(p[15], 0xC0);
    memset(&di2, 0, sizeof di2);
    CHECK_EQ(pa_unpack_device_info(p, n, &di2), PA_OK);
    CHECK(memcmp(&di, &di2, sizeof di) == 0);
    CHECK_EQ(pa_unpack_device_info(p, 21, &di2), PA_ERR_MALFORMED);
    /* out-of-range descriptions (schema ranges): rate 0, rate above max_rate_hz, max above 1000, no sensors */
    p[4] = 0; p[5] = 0;                      /* sample_rate_hz 0 */
    CHECK_EQ(pa_unpack_device_info(p, n, &di2), PA_ERR_MALFORMED);
    p[4] = 0x91; p[5] = 0x01;                /* 401 > max_rate_hz 400 */
    CHECK_EQ(pa_unpack_device_info(p, n, &di2), PA_ERR_MALFORMED);
    p[4] = 0x90;                             /* 400 == max_rate_hz: fine */
    CHECK_EQ(pa_unpack_device_info(p, n, &di2), PA_OK);
    p[6] = 0xE9; p[7] = 0x03;                /* max_rate_hz 1001 */
    CHECK_EQ(pa_unpack_device_info(p, n, &di2), PA_ERR_MALFORMED);
    p[6] = 0x90; p[7] = 0x01;
    p[3] = 0;                                /* sensor_count 0 */
    CHECK_EQ(pa_unpack_device_info(p, n, &di2), PA_ERR_MALFORMED);
    di2 = di;
    di2.sample_rate_hz = 0;
    CHECK_EQ(pa_pack_device_info(&di2, p, sizeof p, &n), PA_ERR_ARG);
    di2 = di;
    di2.sensor_count = 0;
    CHECK_EQ(pa_pack_device_info(&di2, p, sizeof p, &n), PA_ERR_ARG);
    memset(&st, 0, sizeof st);
    st.battery_mv = 3987;
    st.battery_pct = 87;
    st.uptime_s = 0x01020304u;
    st.rx_framing_errors = 65535;
    CHECK_EQ(pa_pack_status(&st, p, sizeof p, &n), PA_OK);
    CHECK_EQ(n, 18);
    CHECK_EQ(p[4], 0x04);
    CHECK_EQ(p[7], 0x01);
    memset(&st2, 0, sizeof st2);
    CHECK_EQ(pa_unpack_status(p, n, &st2), PA_OK);
    CHECK(memcmp(&st, &st2, sizeof st) == 0);
    CHECK_EQ(pa_unpack_status(p, 17, &st2), PA_ERR_MALFORMED);
}

/* Feed bytes one at a time; count frames by result. */
static int feed_all(pa_rx *rx, const uint8_t *d, size_t n, pa_command *last_cmd, int *frames)
{
    size_t i;
    pa_frame f;
    int errors = 0;
    for (i = 0; i < n; i++) {
        int r = pa_rx_feed(rx, d[i], &f);
        if (r == PA_FRAME_READY) {
            (*frames)++;
            if (last_cmd != NULL) pa_parse_command(&f, last_cmd);
        } else if (r < 0) {
            errors++;
        }
    }
    return errors;
}

static void test_rx_decoder(void)
{
    uint8_t stream[4096], junk[400];
    size_t n = 0, w = 0, i;
    pa_tx host;
    pa_rx rx;
    pa_command cmd = {PA_MSG_CMD_SET_RATE, 0, 100, 0}, got;
    int frames = 0, errors;
    pa_tx_init(&host);
    pa_rx_init(&rx);
    /* leading delimiter, a good frame, garbage, a good frame, 300 non-zero bytes (overflow),
       a frame with a flipped bit, a truncated frame, a v2 frame, a good frame */
    stream[w++] = 0x00;
    pa_encode_command(&host, 1, &cmd, stream + w, sizeof stream - w, &n);
    w += n;
    for (i = 0; i < 40; i++) stream[w++] = (uint8_t)(i * 7 + 3); /* no zero inside */
    stream[w++] = 0x00;
    cmd.msg_type = PA_MSG_CMD_IDENTIFY;
    cmd.duration_ms = 1500;
    pa_encode_command(&host, 2, &cmd, stream + w, sizeof stream - w, &n);
    w += n;
    for (i = 0; i < 300; i++) junk[i] = (uint8_t)(1 + i % 250);
    memcpy(stream + w, junk, 300);
    w += 300;
    stream[w++] = 0x00;
    cmd.msg_type = PA_MSG_CMD_STOP;
    pa_encode_command(&host, 3, &cmd, stream + w, sizeof stream - w, &n);
    stream[w + 3] ^= 0x10; /* bit flip in the header */
    w += n;
    pa_encode_command(&host, 4, &cmd, stream + w, sizeof stream - w, &n);
    w += n - 3; /* truncated: last two bytes and the delimiter lost */
    stream[w++] = 0x00;
    {
        uint8_t v2[PA_MAX_WIRE_LEN];
        size_t vn = 0;
        pa_frame_encode_version(0x20, PA_MSG_CMD_START, 9, 0, NULL, 0, v2, sizeof v2, &vn);
        memcpy(stream + w, v2, vn);
        w += vn;
    }
    cmd.msg_type = PA_MSG_CMD_GET_INFO;
    pa_encode_command(&host, 5, &cmd, stream + w, sizeof stream - w, &n);
    w += n;
    errors = feed_all(&rx, stream, w, &got, &frames);
    CHECK_EQ(frames, 3);
    CHECK_EQ(rx.frames_ok, 3);
    /* garbage chunk, 300-byte run (framing), bit flip (CRC), truncated frame: 4 drops in total;
       whether garbage fails at COBS or at CRC depends on its bytes, so only the sum is fixed. */
    CHECK_EQ(rx.crc_errors + rx.framing_errors, 4);
    CHECK(rx.crc_errors >= 1);
    CHECK(rx.framing_errors >= 1);
    CHECK_EQ(rx.version_errors, 1);
    CHECK_EQ(errors, 5);
    CHECK_EQ(got.msg_type, PA_MSG_CMD_GET_INFO);
    CHECK_EQ(got.seq, 4);
    /* the first frame decoded to set_rate 100, the second good one to identify */
    pa_rx_init(&rx);
    frames = 0;
    pa_tx_init(&host);
    cmd.msg_type = PA_MSG_CMD_SET_RATE;
    cmd.rate_hz = 250;
    pa_encode_command(&host, 0, &cmd, stream, sizeof stream, &n);
    feed_all(&rx, stream, n, &got, &frames);
    CHECK_EQ(frames, 1);
    CHECK_EQ(got.msg_type, PA_MSG_CMD_SET_RATE);
    CHECK_EQ(got.rate_hz, 250);
    CHECK_EQ(got.seq, 0);
    /* a COBS block that ends early (code says 4 data bytes, delimiter after 2) */
    {
        const uint8_t bad[] = {0x05, 0x11, 0x22, 0x00};
        errors = feed_all(&rx, bad, sizeof bad, NULL, &frames);
        CHECK_EQ(errors, 1);
        CHECK_EQ(rx.framing_errors, 1);
        CHECK_EQ(rx.crc_errors, 0);
    }
}

static void test_commands(void)
{
    uint8_t wire[64], raw[64];
    size_t n = 0, rn = 0;
    pa_tx tx;
    pa_frame f;
    pa_command c = {PA_MSG_CMD_IDENTIFY, 0, 0, 700}, got;
    pa_tx_init(&tx);
    CHECK_EQ(pa_encode_command(&tx, 0, &c, wire, sizeof wire, &n), PA_OK);
    CHECK_EQ(n, 14);
    pa_cobs_decode(wire, n - 1, raw, sizeof raw, &rn);
    CHECK_EQ(pa_frame_parse(raw, rn, &f), PA_OK);
    CHECK_EQ(pa_parse_command(&f, &got), PA_OK);
    CHECK_EQ(got.duration_ms, 700);
    f.payload_len = 1;
    CHECK_EQ(pa_parse_command(&f, &got), PA_ERR_MALFORMED);
    f.msg_type = PA_MSG_IMU_SAMPLE;
    CHECK_EQ(pa_parse_command(&f, &got), PA_ERR_TYPE);
    c.msg_type = PA_MSG_ACK;
    CHECK_EQ(pa_encode_command(&tx, 0, &c, wire, sizeof wire, &n), PA_ERR_TYPE);
}

static void test_hid_and_helpers(void)
{
    uint8_t wire[146], report[PA_HID_REPORT_LEN];
    size_t off = 0, i;
    int lens[4], k = 0;
    for (i = 0; i < sizeof wire; i++) wire[i] = (uint8_t)(i + 1);
    while (off < sizeof wire && k < 4) lens[k++] = pa_hid_next_report(wire, sizeof wire, &off, report);
    CHECK_EQ(k, 3);
    CHECK_EQ(lens[0], 63);
    CHECK_EQ(lens[1], 63);
    CHECK_EQ(lens[2], 20);
    CHECK_EQ(report[0], 20);
    CHECK_EQ(report[1], 127);
    CHECK_EQ(report[20], 146);
    CHECK_EQ(report[21], 0);
    CHECK_EQ(report[63], 0);
    CHECK_EQ(pa_acc_from_q8(256), 200);    /* 1 m/s^2 */
    CHECK_EQ(pa_acc_from_q8(-256), -200);
    CHECK_EQ(pa_acc_from_q8(2510), 1961);  /* 9.805 m/s^2 */
    CHECK_EQ(pa_acc_from_q8(1), 1);        /* 0.78 LSB rounds to 1 */
    CHECK_EQ(pa_acc_from_q8(-1), -1);
    CHECK_EQ(pa_saturate_i16(40000), 32767);
    CHECK_EQ(pa_saturate_i16(-40000), -32768);
}

int main(void)
{
    test_crc();
    test_cobs();
    test_frame_bytes();
    test_imu_sample();
    test_other_messages();
    test_rx_decoder();
    test_commands();
    test_hid_and_helpers();
    printf("test_proto: %d checks, %d failures\n", checks, failures);
    return failures == 0 ? EXIT_SUCCESS : EXIT_FAILURE;
}
