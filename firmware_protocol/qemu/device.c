/* The wearable's protocol behaviour (see device.h). */
#include "device.h"

#include "motion_table.h"

#define MAX_BURST 4u /* samples per device_tick when catching up */

/* ---- log lines: "poseaug-fw: event=NAME key=value ...\n" (no printf on the device) ---- */

typedef struct {
    char buf[200];
    uint32_t n;
} line;

static void put_s(line *l, const char *s)
{
    while (*s != '\0' && l->n + 2u < sizeof l->buf) l->buf[l->n++] = *s++;
}

static void put_u(line *l, uint32_t v)
{
    char digits[10];
    uint32_t k = 0;
    do {
        digits[k++] = (char)('0' + v % 10u);
        v /= 10u;
    } while (v != 0u);
    while (k > 0u && l->n + 2u < sizeof l->buf) l->buf[l->n++] = digits[--k];
}

static void put_kv(line *l, const char *key, uint32_t v)
{
    put_s(l, " ");
    put_s(l, key);
    put_s(l, "=");
    put_u(l, v);
}

static void start_line(line *l, const char *event, uint32_t now_us)
{
    l->n = 0;
    put_s(l, "poseaug-fw: event=");
    put_s(l, event);
    put_kv(l, "t_us", now_us);
}

static void end_line(device *d, line *l)
{
    l->buf[l->n++] = '\n';
    l->buf[l->n] = '\0';
    if (d->io.log != NULL) d->io.log(l->buf);
}

static void put_counters(device *d, line *l)
{
    put_kv(l, "frames_sent", d->frames_sent);
    put_kv(l, "imu_sent", d->imu_sent);
    put_kv(l, "tx_dropped", d->tx_dropped);
    put_kv(l, "commands", d->commands);
    put_kv(l, "commands_dropped", d->commands_dropped);
    put_kv(l, "streaming", d->streaming);
    put_kv(l, "rate_hz", d->rate_hz);
}

/* ---- frames ---- */

static uint16_t sat16(uint32_t v) { return (uint16_t)(v > 0xFFFFu ? 0xFFFFu : v); }

/* Queue the frame just encoded into d->wire; a frame with no room is dropped and counted (its
   seq is used all the same: the host sees the drop). */
static void queue(device *d, int status, size_t n, int is_imu)
{
    if (status != PA_OK) return; /* only reachable with a corrupt motion table or a library bug */
    if (txq_push(&d->out, d->wire, n) != 0) {
        d->tx_dropped++;
        return;
    }
    d->frames_sent++;
    if (is_imu) d->imu_sent++;
}

static void send_info(device *d, uint32_t now_us)
{
    pa_device_info_msg m;
    size_t n = 0;
    uint8_t i;
    m.fw_major = DEVICE_FW_MAJOR;
    m.fw_minor = DEVICE_FW_MINOR;
    m.fw_patch = DEVICE_FW_PATCH;
    m.sensor_count = motion_sensor_count;
    m.sample_rate_hz = d->rate_hz;
    m.max_rate_hz = DEVICE_MAX_RATE_HZ;
    m.acc_range_g = PA_ACC_RANGE_G;
    m.flags = (uint8_t)((motion_has_gyro ? PA_DEVICE_FLAG_HAS_GYRO : 0u) | (d->streaming ? PA_DEVICE_FLAG_STREAMING : 0u));
    m.gyro_range_dps = PA_GYRO_RANGE_DPS;
    m.device_id = DEVICE_ID;
    for (i = 0; i < PA_MAX_SENSORS; i++) m.site_ids[i] = i < motion_sensor_count ? motion_site_ids[i] : PA_SITE_UNASSIGNED;
    queue(d, pa_encode_device_info(&d->tx, now_us, &m, d->wire, sizeof d->wire, &n), n, 0);
}

static void send_status(device *d, uint32_t t_us)
{
    pa_status_msg m;
    size_t n = 0;
    line l;
    uint16_t seq = d->tx.seq; /* the status frame's own seq: frames numbered before it = seq */
    m.battery_mv = 0;   /* unknown: the emulated board has no battery */
    m.battery_pct = 255;
    m.flags = d->streaming ? PA_STATUS_FLAG_STREAMING : 0u;
    m.uptime_s = d->uptime_s;
    m.i2c_errors = 0;
    m.sensor_resets = 0;
    m.tx_dropped = sat16(d->tx_dropped);
    m.rx_crc_errors = d->rx.crc_errors;
    m.rx_framing_errors = d->rx.framing_errors;
    /* log first: the counters are those of the frames before this status frame */
    start_line(&l, "status", t_us);
    put_kv(&l, "seq", seq);
    put_counters(d, &l);
    put_kv(&l, "rx_crc_errors", d->rx.crc_errors);
    put_kv(&l, "rx_framing_errors", d->rx.framing_errors);
    end_line(d, &l);
    queue(d, pa_encode_status(&d->tx, t_us, &m, d->wire, sizeof d->wire, &n), n, 0);
}

static void send_sample(device *d, uint32_t t_us)
{
    pa_imu_sample_msg m;
    size_t n = 0;
    uint8_t s;
    int k;
    const motion_sensor_rec *row = &motion_table[d->table_row * motion_sensor_count];
    m.sensor_count = motion_sensor_count;
    m.flags = motion_has_gyro ? PA_IMU_FLAG_HAS_GYRO : 0u;
    for (s = 0; s < motion_sensor_count; s++) {
        pa_imu_sample_sensors_rec *r = &m.sensors[s];
        r->site_id = motion_site_ids[s];
        r->status = row[s].status;
        for (k = 0; k < 4; k++) r->quat_wxyz[k] = row[s].quat_wxyz[k];
        for (k = 0; k < 3; k++) r->acc_m_s2[k] = row[s].acc_m_s2[k];
        for (k = 0; k < 3; k++) r->gyro_rad_s[k] = row[s].gyro_rad_s[k];
    }
    queue(d, pa_encode_imu_sample(&d->tx, t_us, &m, d->wire, sizeof d->wire, &n), n, 1);
    d->last_sample_us = t_us;
    d->samples_since_start++;
    d->table_row = d->table_row + 1u == motion_samples ? 0u : d->table_row + 1u;
}

/* ---- the sample schedule: sample k after an anchor t0 is due at t0 + floor(k * 1e6 / rate) ---- */

static void schedule_from(device *d, uint32_t t0_us)
{
    d->next_sample_us = t0_us;
    d->phase = 0;
}

static void schedule_advance(device *d)
{
    d->next_sample_us += 1000000u / d->rate_hz;
    d->phase += 1000000u % d->rate_hz;
    if (d->phase >= d->rate_hz) {
        d->phase -= d->rate_hz;
        d->next_sample_us++;
    }
}

static int due(uint32_t now_us, uint32_t t_us) { return (int32_t)(now_us - t_us) >= 0; }

/* ---- commands ---- */

static void log_command(device *d, const char *event, const pa_frame *f, int result, uint32_t now_us)
{
    line l;
    start_line(&l, event, now_us);
    put_kv(&l, "type", f->msg_type);
    put_kv(&l, "seq", f->seq);
    if (result >= 0) put_kv(&l, "result", (uint32_t)result);
    put_counters(d, &l);
    end_line(d, &l);
}

static void on_command(device *d, const pa_frame *f, uint32_t now_us)
{
    pa_command cmd;
    pa_ack_msg ack;
    size_t n = 0;
    int st;
    d->commands++;
    if (d->drop_left > 0u) {
        d->drop_left--;
        d->commands_dropped++;
        log_command(d, "command_dropped", f, -1, now_us);
        return;
    }
    st = pa_parse_command(f, &cmd);
    ack.acked_type = f->msg_type;
    ack.acked_seq = f->seq;
    ack.result = PA_ACK_OK;
    if (st == PA_ERR_TYPE) {
        ack.result = PA_ACK_UNKNOWN_COMMAND;
    } else if (st != PA_OK) {
        ack.result = PA_ACK_BAD_LENGTH;
    } else if (cmd.msg_type == PA_MSG_CMD_START) {
        if (!d->streaming) { /* idempotent: a resent start changes nothing */
            d->streaming = 1;
            d->samples_since_start = 0;
            schedule_from(d, now_us);
        }
    } else if (cmd.msg_type == PA_MSG_CMD_STOP) {
        d->streaming = 0;
    } else if (cmd.msg_type == PA_MSG_CMD_SET_RATE) {
        if (cmd.rate_hz == 0u || cmd.rate_hz > DEVICE_MAX_RATE_HZ) {
            ack.result = PA_ACK_BAD_ARGUMENT;
        } else {
            d->rate_hz = cmd.rate_hz;
            if (d->streaming && d->samples_since_start > 0u) { /* the next sample one new period after the last */
                schedule_from(d, d->last_sample_us);
                schedule_advance(d);
            }
        }
    } else if (cmd.msg_type == PA_MSG_CMD_IDENTIFY) {
        d->identifying = 1;
        d->identify_until_us = now_us + (uint32_t)cmd.duration_ms * 1000u;
        if (d->io.led != NULL) d->io.led(1);
    }
    queue(d, pa_encode_ack(&d->tx, now_us, &ack, d->wire, sizeof d->wire, &n), n, 0);
    if (st == PA_OK && cmd.msg_type == PA_MSG_CMD_GET_INFO) send_info(d, now_us);
    log_command(d, "command", f, ack.result, now_us);
}

/* ---- entry points ---- */

void device_init(device *d, const device_options *opt, const device_io *io, uint32_t now_us)
{
    line l;
    d->io = *io;
    pa_tx_init(&d->tx);
    pa_rx_init(&d->rx);
    txq_init(&d->out);
    d->streaming = 0;
    d->identifying = 0;
    d->rate_hz = motion_rate_hz;
    d->phase = 0;
    d->next_sample_us = now_us;
    d->last_sample_us = now_us;
    d->samples_since_start = 0;
    d->table_row = 0;
    d->next_status_us = now_us + DEVICE_STATUS_PERIOD_US;
    d->uptime_s = 0;
    d->identify_until_us = now_us;
    d->drop_left = opt->drop_commands;
    d->frames_sent = d->imu_sent = d->tx_dropped = d->commands = d->commands_dropped = 0;
    start_line(&l, "boot", now_us);
    put_kv(&l, "table_samples", motion_samples);
    put_kv(&l, "sensors", motion_sensor_count);
    put_kv(&l, "drop_commands", opt->drop_commands);
    put_counters(d, &l);
    end_line(d, &l);
    send_info(d, now_us);
}

void device_on_byte(device *d, uint8_t byte, uint32_t now_us)
{
    pa_frame f;
    if (pa_rx_feed(&d->rx, byte, &f) == PA_FRAME_READY) on_command(d, &f, now_us);
}

void device_tick(device *d, uint32_t now_us)
{
    uint32_t burst = 0;
    while (d->streaming && due(now_us, d->next_sample_us) && burst < MAX_BURST) {
        send_sample(d, d->next_sample_us);
        schedule_advance(d);
        burst++;
    }
    if (due(now_us, d->next_status_us)) {
        d->uptime_s++;
        send_status(d, d->next_status_us);
        d->next_status_us += DEVICE_STATUS_PERIOD_US;
    }
    if (d->identifying && due(now_us, d->identify_until_us)) {
        d->identifying = 0;
        if (d->io.led != NULL) d->io.led(0);
    }
}
