/*
 * virtual_device: a host program that plays a recorded IMU file as the wearable would, through
 * the real C library. It is the device end of end-to-end tests (pty + pyserial) and a stand-in
 * for hardware during development.
 *
 *   virtual_device [options] RECORDING.pimu
 *     -o PATH          write to PATH (a tty is put in raw mode); default stdout
 *     --fd N           write to an already open descriptor (e.g. a pty master from the caller)
 *     --pty            create a pseudo-terminal, print its slave path on stderr, write to it
 *     --speed X        playback speed (1 = the recorded rate, 0 = as fast as possible)
 *     --loops N        play N times (0 = forever); seq and timestamps keep running
 *     --start-seq N    first sequence number (default 0)
 *     --status-every N send a status heartbeat after every N samples (default 0 = never)
 *     --no-info        do not send the device_info frame first
 *     --commands       act on host commands read from the same descriptor: start idle, stream
 *                      after cmd_start, ack every command; timestamps come from the device clock
 *                      and the pace from the current rate (cmd_set_rate)
 *     --baud B         line speed when PATH is a real serial port
 *
 * Recording format (little-endian, see PROTOCOL.md): "PAIMUREC", u16 version 1, u8 sensor_count,
 * u8 flags (bit0 gyro), u32 rate in mHz, u32 sample_count, u8 site_ids[8], then per sample
 * u32 timestamp_us and per sensor u8 status, i16 quat_wxyz[4], i16 acc[3], i16 gyro[3] if flagged,
 * all already in wire fixed point.
 */
#define _DEFAULT_SOURCE
#define _XOPEN_SOURCE 700

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "poseaug_proto.h"

#define REC_HEADER_LEN 28

typedef struct {
    uint8_t sensor_count, flags;
    uint32_t rate_mhz, samples;
    uint8_t site_ids[8];
    const uint8_t *data; /* sample records */
    size_t rec_len;      /* bytes per sample */
} recording;

typedef struct {
    const char *out_path;
    int fd;
    int use_pty;
    double speed;
    long loops;
    unsigned long start_seq;
    long status_every;
    int no_info;
    int commands;
    long baud;
} options;

static volatile sig_atomic_t stop_requested = 0;
static void on_signal(int sig)
{
    (void)sig;
    stop_requested = 1;
}

static void die(const char *msg)
{
    fprintf(stderr, "virtual_device: %s\n", msg);
    exit(2);
}

static uint16_t rd16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static int16_t rds16(const uint8_t *p)
{
    uint16_t u = rd16(p);
    return (int16_t)(u < 0x8000u ? (int32_t)u : (int32_t)u - 65536);
}
static uint32_t rd32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static uint8_t *read_file(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    uint8_t *buf = NULL;
    size_t cap = 0, n = 0, got;
    if (f == NULL) {
        perror(path);
        exit(2);
    }
    do {
        if (n == cap) {
            cap = cap ? cap * 2 : 65536;
            buf = realloc(buf, cap);
            if (buf == NULL) die("out of memory");
        }
        got = fread(buf + n, 1, cap - n, f);
        n += got;
    } while (got > 0);
    fclose(f);
    *len = n;
    return buf;
}

static void parse_recording(const uint8_t *b, size_t len, recording *r)
{
    if (len < REC_HEADER_LEN || memcmp(b, "PAIMUREC", 8) != 0) die("not a PAIMUREC recording");
    if (rd16(b + 8) != 1) die("unsupported recording version");
    r->sensor_count = b[10];
    r->flags = b[11];
    r->rate_mhz = rd32(b + 12);
    r->samples = rd32(b + 16);
    memcpy(r->site_ids, b + 20, 8);
    if (r->sensor_count < 1 || r->sensor_count > PA_MAX_SENSORS) die("sensor_count must be 1..8");
    if (r->rate_mhz == 0) die("rate must be > 0");
    r->rec_len = 4 + (size_t)r->sensor_count * ((r->flags & 1u) ? 21u : 15u);
    if ((len - REC_HEADER_LEN) / r->rec_len < r->samples) die("recording shorter than its sample_count");
    r->data = b + REC_HEADER_LEN;
}

static void sample_msg(const recording *r, uint32_t i, pa_imu_sample_msg *m, uint32_t *ts)
{
    const uint8_t *p = r->data + (size_t)i * r->rec_len;
    uint8_t s;
    int k;
    memset(m, 0, sizeof *m);
    *ts = rd32(p);
    p += 4;
    m->sensor_count = r->sensor_count;
    m->flags = (r->flags & 1u) ? PA_IMU_FLAG_HAS_GYRO : 0;
    for (s = 0; s < r->sensor_count; s++) {
        pa_imu_sample_sensors_rec *q = &m->sensors[s];
        q->site_id = r->site_ids[s];
        q->status = *p++;
        for (k = 0; k < 4; k++, p += 2) q->quat_wxyz[k] = rds16(p);
        for (k = 0; k < 3; k++, p += 2) q->acc_m_s2[k] = rds16(p);
        if (r->flags & 1u)
            for (k = 0; k < 3; k++, p += 2) q->gyro_rad_s[k] = rds16(p);
    }
}

static int64_t now_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (int64_t)t.tv_sec * 1000000000 + t.tv_nsec;
}

/* Write everything unless a stop is requested. Waiting for room with poll() (not inside a
 * blocking write) keeps SIGTERM/SIGINT effective while nobody reads the pty: the kernel buffer
 * fills within a second at 200 Hz and a write() could otherwise block for ever. */
static void write_all(int fd, const uint8_t *b, size_t n)
{
    while (n > 0 && !stop_requested) {
        struct pollfd p = {fd, POLLOUT, 0};
        ssize_t w;
        int r = poll(&p, 1, 100);
        if (r < 0 && errno != EINTR) {
            perror("virtual_device: poll");
            exit(3);
        }
        if (r <= 0) continue; /* timeout or signal: check stop_requested again */
        w = write(fd, b, n);
        if (w < 0) {
            if (errno == EINTR || errno == EAGAIN) continue;
            perror("virtual_device: write");
            exit(3);
        }
        b += w;
        n -= (size_t)w;
    }
}

static speed_t baud_const(long b)
{
    switch (b) {
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
    case 57600: return B57600;
    case 115200: return B115200;
    case 230400: return B230400;
    case 460800: return B460800;
    case 921600: return B921600;
    default: die("unsupported --baud"); return B0;
    }
}

/* Raw mode: no line discipline may touch the bytes (CR/LF mapping, XON/XOFF, echo). */
static void make_raw(int fd, long baud)
{
    struct termios t;
    if (!isatty(fd) || tcgetattr(fd, &t) != 0) return;
    cfmakeraw(&t);
    t.c_cflag |= CLOCAL | CREAD;
    t.c_cc[VMIN] = 0;
    t.c_cc[VTIME] = 0;
    if (baud > 0) {
        cfsetispeed(&t, baud_const(baud));
        cfsetospeed(&t, baud_const(baud));
    }
    tcsetattr(fd, TCSANOW, &t);
}

static const char USAGE[] =
    "usage: virtual_device [-o PATH | --fd N | --pty] [--speed X] [--loops N] [--start-seq N]\n"
    "                      [--status-every N] [--no-info] [--commands] [--baud B] RECORDING.pimu\n"
    "\n"
    "Play a recorded IMU file as the wearable would, through the C protocol library.\n"
    "  -o PATH           write to PATH (a tty is put in raw mode); default stdout\n"
    "  --fd N            write to an already open descriptor (e.g. a pty master)\n"
    "  --pty             create a pseudo-terminal and print its slave path on stderr\n"
    "  --speed X         playback speed (1 = recorded rate, 0 = as fast as possible)\n"
    "  --loops N         play N times (0 = forever); seq and timestamps keep running\n"
    "  --start-seq N     first sequence number (default 0)\n"
    "  --status-every N  a status heartbeat after every N samples (0 = never)\n"
    "  --no-info         do not send the device_info frame first\n"
    "  --commands        start idle, stream after cmd_start, ack every host command\n"
    "  --baud B          line speed when PATH is a real serial port\n"
    "SIGTERM or SIGINT stops it (within 0.1 s, even while nobody reads).\n";

static void parse_args(int argc, char **argv, options *o, const char **rec_path)
{
    int i;
    memset(o, 0, sizeof *o);
    o->fd = -1;
    o->speed = 1.0;
    o->loops = 1;
    *rec_path = NULL;
    for (i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = (i + 1 < argc) ? argv[i + 1] : NULL;
#define NEED_VALUE() do { if (v == NULL) die("missing option value"); i++; } while (0)
        if (strcmp(a, "-o") == 0) { NEED_VALUE(); o->out_path = v; }
        else if (strcmp(a, "--fd") == 0) { NEED_VALUE(); o->fd = atoi(v); }
        else if (strcmp(a, "--pty") == 0) o->use_pty = 1;
        else if (strcmp(a, "--speed") == 0) { NEED_VALUE(); o->speed = atof(v); }
        else if (strcmp(a, "--loops") == 0) { NEED_VALUE(); o->loops = atol(v); }
        else if (strcmp(a, "--start-seq") == 0) { NEED_VALUE(); o->start_seq = strtoul(v, NULL, 0); }
        else if (strcmp(a, "--status-every") == 0) { NEED_VALUE(); o->status_every = atol(v); }
        else if (strcmp(a, "--no-info") == 0) o->no_info = 1;
        else if (strcmp(a, "--commands") == 0) o->commands = 1;
        else if (strcmp(a, "--baud") == 0) { NEED_VALUE(); o->baud = atol(v); }
        else if (strcmp(a, "-h") == 0 || strcmp(a, "--help") == 0) {
            fputs(USAGE, stdout);
            exit(0);
        }
        else if (a[0] == '-' && a[1] != '\0') die("unknown option (see --help)");
        else *rec_path = a;
#undef NEED_VALUE
    }
    if (*rec_path == NULL) die("missing RECORDING (see --help)");
    if (o->speed < 0) die("--speed must be >= 0");
}

static int open_output(const options *o)
{
    int fd;
    if (o->use_pty) {
        int m = posix_openpt(O_RDWR | O_NOCTTY);
        if (m < 0 || grantpt(m) != 0 || unlockpt(m) != 0) die("cannot create a pty");
        fd = m;
        {
            /* keep a slave descriptor open so writes do not fail before a reader opens it */
            int s = open(ptsname(m), O_RDWR | O_NOCTTY);
            if (s >= 0) make_raw(s, 0);
        }
        fprintf(stderr, "virtual_device: pty %s\n", ptsname(m));
        return fd;
    }
    if (o->fd >= 0) fd = o->fd;
    else if (o->out_path != NULL) {
        fd = open(o->out_path, (o->commands ? O_RDWR : O_WRONLY | O_CREAT | O_TRUNC) | O_NOCTTY, 0644);
        if (fd < 0) {
            perror(o->out_path);
            exit(2);
        }
    } else fd = o->commands ? -1 : STDOUT_FILENO;
    if (fd < 0) die("--commands needs -o TTY, --fd or --pty");
    make_raw(fd, o->baud);
    return fd;
}

typedef struct {
    pa_tx tx;
    int fd;
    recording rec;
    int64_t t0_ns;
    double clock_scale; /* device seconds per wall second: --speed, so a sped-up replay keeps the rate's spacing */
    uint16_t rate_hz;
    int streaming;
    pa_status_msg status;
} device;

static uint32_t device_time_us(const device *d, int64_t wall_ns)
{
    return (uint32_t)(uint64_t)((double)(wall_ns - d->t0_ns) * d->clock_scale / 1000.0);
}

static uint32_t device_clock_us(const device *d) { return device_time_us(d, now_ns()); }

static void send_info(device *d, uint32_t ts)
{
    pa_device_info_msg di;
    uint8_t w[PA_MAX_WIRE_LEN];
    size_t n = 0;
    int i;
    memset(&di, 0, sizeof di);
    di.fw_major = 0;
    di.fw_minor = 1;
    di.fw_patch = 0;
    di.sensor_count = d->rec.sensor_count;
    di.sample_rate_hz = d->rate_hz;
    di.max_rate_hz = 1000;
    di.acc_range_g = PA_ACC_RANGE_G;
    di.gyro_range_dps = PA_GYRO_RANGE_DPS;
    di.flags = (uint8_t)(((d->rec.flags & 1u) ? PA_DEVICE_FLAG_HAS_GYRO : 0u) |
                         (d->streaming ? PA_DEVICE_FLAG_STREAMING : 0u));
    di.device_id = 0x56444556u; /* "VDEV" */
    for (i = 0; i < d->rec.sensor_count; i++) di.site_ids[i] = d->rec.site_ids[i];
    if (pa_encode_device_info(&d->tx, ts, &di, w, sizeof w, &n) == PA_OK) write_all(d->fd, w, n);
}

static void send_status(device *d, uint32_t ts)
{
    uint8_t w[PA_MAX_WIRE_LEN];
    size_t n = 0;
    d->status.battery_mv = 0;   /* unknown: powered by the host */
    d->status.battery_pct = 255;
    d->status.flags = d->streaming ? PA_STATUS_FLAG_STREAMING : 0;
    d->status.uptime_s = (uint32_t)((now_ns() - d->t0_ns) / 1000000000);
    if (pa_encode_status(&d->tx, ts, &d->status, w, sizeof w, &n) == PA_OK) write_all(d->fd, w, n);
}

static void handle_command(device *d, const pa_frame *f)
{
    pa_command cmd;
    pa_ack_msg ack;
    uint8_t w[PA_MAX_WIRE_LEN];
    size_t n = 0;
    int st = pa_parse_command(f, &cmd);
    ack.acked_type = f->msg_type;
    ack.acked_seq = f->seq;
    ack.result = PA_ACK_OK;
    if (st == PA_ERR_TYPE) ack.result = PA_ACK_UNKNOWN_COMMAND;
    else if (st != PA_OK) ack.result = PA_ACK_BAD_LENGTH;
    else if (cmd.msg_type == PA_MSG_CMD_START) d->streaming = 1;
    else if (cmd.msg_type == PA_MSG_CMD_STOP) d->streaming = 0;
    else if (cmd.msg_type == PA_MSG_CMD_SET_RATE) {
        if (cmd.rate_hz == 0 || cmd.rate_hz > 1000) ack.result = PA_ACK_BAD_ARGUMENT;
        else d->rate_hz = cmd.rate_hz;
    } else if (cmd.msg_type == PA_MSG_CMD_IDENTIFY) {
        fprintf(stderr, "virtual_device: identify for %u ms\n", (unsigned)cmd.duration_ms);
    }
    if (pa_encode_ack(&d->tx, device_clock_us(d), &ack, w, sizeof w, &n) == PA_OK) write_all(d->fd, w, n);
    if (st == PA_OK && cmd.msg_type == PA_MSG_CMD_GET_INFO) send_info(d, device_clock_us(d));
}

/* Read and act on pending host bytes, waiting at most until deadline_ns. */
static void service_input(device *d, pa_rx *rx, int64_t deadline_ns)
{
    uint8_t buf[256];
    pa_frame f;
    for (;;) {
        int64_t left = deadline_ns - now_ns();
        struct pollfd p = {d->fd, POLLIN, 0};
        int timeout_ms = left > 0 ? (int)((left + 999999) / 1000000) : 0;
        int r = poll(&p, 1, timeout_ms);
        ssize_t k, i;
        if (stop_requested) return;
        if (r <= 0) {
            if (r < 0 && errno != EINTR) return;
            if (now_ns() >= deadline_ns) return;
            continue;
        }
        if (p.revents & (POLLERR | POLLNVAL)) return;
        k = read(d->fd, buf, sizeof buf);
        if (k <= 0) { /* no reader on the other end yet (pty): do not spin */
            struct timespec ts = {0, 1000000};
            nanosleep(&ts, NULL);
            if (now_ns() >= deadline_ns) return;
            continue;
        }
        for (i = 0; i < k; i++) {
            if (pa_rx_feed(rx, buf[i], &f) == PA_FRAME_READY) handle_command(d, &f);
        }
        d->status.rx_crc_errors = rx->crc_errors;
        d->status.rx_framing_errors = rx->framing_errors;
    }
}

static void sleep_until(int64_t t_ns)
{
    struct timespec ts;
    ts.tv_sec = (time_t)(t_ns / 1000000000);
    ts.tv_nsec = (long)(t_ns % 1000000000);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR && !stop_requested) {
    }
}

int main(int argc, char **argv)
{
    options o;
    const char *rec_path;
    size_t len;
    uint8_t *file;
    device d;
    pa_rx rx;
    pa_imu_sample_msg m;
    uint8_t w[PA_MAX_WIRE_LEN];
    size_t n = 0;
    uint32_t ts, ts_first, span_us, period_us;
    long loop;
    uint64_t sent = 0;

    parse_args(argc, argv, &o, &rec_path);
    file = read_file(rec_path, &len);
    memset(&d, 0, sizeof d);
    parse_recording(file, len, &d.rec);
    {
        /* No SA_RESTART: a signal interrupts poll/nanosleep/write so the loops see stop_requested. */
        struct sigaction sa;
        memset(&sa, 0, sizeof sa);
        sa.sa_handler = on_signal;
        sigemptyset(&sa.sa_mask);
        sigaction(SIGINT, &sa, NULL);
        sigaction(SIGTERM, &sa, NULL);
    }
    signal(SIGPIPE, SIG_IGN);
    d.fd = open_output(&o);
    pa_tx_init(&d.tx);
    d.tx.seq = (uint16_t)o.start_seq;
    pa_rx_init(&rx);
    d.t0_ns = now_ns();
    d.clock_scale = o.speed > 0 ? o.speed : 1.0;
    d.rate_hz = (uint16_t)((d.rec.rate_mhz + 500u) / 1000u);
    if (d.rate_hz == 0) d.rate_hz = 1;
    d.streaming = !o.commands;
    period_us = (uint32_t)(1000000000ull / d.rec.rate_mhz);
    ts_first = d.rec.samples ? rd32(d.rec.data) : 0;
    span_us = d.rec.samples ? rd32(d.rec.data + (size_t)(d.rec.samples - 1) * d.rec.rec_len) - ts_first : 0;

    if (!o.no_info) send_info(&d, o.commands ? device_clock_us(&d) : ts_first);

    if (o.commands) {
        /* Device clock and current rate drive the stream; the recording supplies the values. */
        uint32_t i = 0;
        int64_t next = now_ns(), due;
        loop = 0;
        while (!stop_requested) {
            service_input(&d, &rx, next);
            if (stop_requested) break;
            if (now_ns() < next) continue;
            due = next; /* a sample is stamped when it was due, not when a busy host let us write it */
            next += (int64_t)(1000000000.0 / (d.rate_hz * (o.speed > 0 ? o.speed : 1.0)));
            if (!d.streaming) continue;
            sample_msg(&d.rec, i, &m, &ts);
            if (pa_encode_imu_sample(&d.tx, device_time_us(&d, due), &m, w, sizeof w, &n) == PA_OK) write_all(d.fd, w, n);
            sent++;
            if (o.status_every > 0 && sent % (uint64_t)o.status_every == 0) send_status(&d, device_clock_us(&d));
            if (++i == d.rec.samples) {
                i = 0;
                if (o.loops > 0 && ++loop >= o.loops) break;
            }
        }
    } else {
        /* Recorded timestamps drive the stream: loop k is shifted by k * (span + one period). */
        for (loop = 0; (o.loops == 0 || loop < o.loops) && !stop_requested; loop++) {
            uint32_t i;
            uint64_t shift = (uint64_t)loop * ((uint64_t)span_us + period_us);
            for (i = 0; i < d.rec.samples && !stop_requested; i++) {
                sample_msg(&d.rec, i, &m, &ts);
                if (o.speed > 0) {
                    double rel_us = (double)(ts - ts_first) + (double)shift;
                    sleep_until(d.t0_ns + (int64_t)(rel_us * 1000.0 / o.speed));
                }
                ts = (uint32_t)(ts + shift);
                if (pa_encode_imu_sample(&d.tx, ts, &m, w, sizeof w, &n) != PA_OK) die("cannot encode a sample");
                write_all(d.fd, w, n);
                sent++;
                if (o.status_every > 0 && sent % (uint64_t)o.status_every == 0) send_status(&d, ts);
            }
        }
    }
    /* after a stop nobody may be reading: tcdrain would wait for ever */
    if (!stop_requested && isatty(d.fd)) tcdrain(d.fd);
    fprintf(stderr, "virtual_device: sent %llu samples\n", (unsigned long long)sent);
    free(file);
    return 0;
}
