/*
 * The emulated wearable: the device application (device.c) on the MPS2-AN385 board, linked
 * with the real protocol library. One polled main loop: read UART bytes into the protocol
 * decoder, let the device emit what is due, drain the output queue into the UART, and sleep
 * (WFI) until SysTick (1 kHz) or a UART interrupt wakes the core.
 *
 * Boot options come from the semihosting command line (QEMU: -semihosting-config
 * enable=on,arg=...): "drop-commands=N" turns on the test fault of device.h. Unknown options
 * are logged and ignored. Events are logged over semihosting (see semihost.h).
 */
#include "board.h"
#include "clock.h"
#include "device.h"
#include "semihost.h"
#include "uart.h"

#define UART_BAUD 921600u /* the host's default --baud (PROTOCOL.md: >= 230400 for 100 Hz) */

static device dev;
static char cmdline[160];

static void log_line(const char *text) { semihost_write(text); }
static void led(int on) { FPGAIO_LED0 = on ? 1u : 0u; }

/* A decimal number ending the option: 1 and *out, or 0 for anything else. */
static int parse_u32(const char *s, uint32_t *out)
{
    uint32_t v = 0;
    if (*s < '0' || *s > '9') return 0;
    while (*s >= '0' && *s <= '9') {
        uint32_t digit = (uint32_t)(*s++ - '0');
        if (v > (0xFFFFFFFFu - digit) / 10u) return 0; /* would overflow */
        v = v * 10u + digit;
    }
    if (*s != '\0' && *s != ' ') return 0;
    *out = v;
    return 1;
}

static int starts_with(const char *s, const char *prefix)
{
    while (*prefix != '\0')
        if (*s++ != *prefix++) return 0;
    return 1;
}

/* Options after argv[0] (the image path, or whatever the first semihosting arg is). */
static void parse_options(char *s, device_options *opt)
{
    int first = 1;
    while (*s != '\0') {
        while (*s == ' ') s++;
        if (*s == '\0') break;
        if (first) {
            first = 0;
        } else if (starts_with(s, "drop-commands=")) {
            if (!parse_u32(s + 14, &opt->drop_commands)) semihost_write("poseaug-fw: event=bad_option drop-commands\n");
        } else {
            semihost_write("poseaug-fw: event=bad_option ignored\n");
        }
        while (*s != '\0' && *s != ' ') s++;
    }
}

int main(void)
{
    device_options opt = {0};
    device_io io = {log_line, led};
    clock_init();
    uart_init(UART_BAUD);
    if (semihost_cmdline(cmdline, sizeof cmdline) >= 0) parse_options(cmdline, &opt);
    board_irq_enable();
    device_init(&dev, &opt, &io, clock_us());
    for (;;) {
        uint8_t b;
        int rx = 0;
        while (uart_try_get(&b)) {
            device_on_byte(&dev, b, clock_us());
            rx = 1;
        }
        device_tick(&dev, clock_us());
        while (txq_peek(&dev.out, &b) && uart_try_put(b)) txq_drop_front(&dev.out);
        /* Sleep unless a byte came in (the next may already wait) or samples are still due:
           a busy transmitter wakes us with its interrupt, everything else with the 1 ms tick. */
        if (!rx && !(dev.streaming && (int32_t)(clock_us() - dev.next_sample_us) >= 0)) board_wfi();
    }
}
