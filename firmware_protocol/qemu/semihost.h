/*
 * Arm semihosting (BKPT 0xAB): the emulator's side channel. The firmware reads its boot
 * options from the semihosting command line (QEMU: -semihosting-config enable=on,arg=...) and
 * writes one log line per event to the emulator's stdout, so a test can compare what the
 * firmware says it sent with what the host decoded.
 *
 * Without semihosting (QEMU run without it, or real hardware without a debugger) the BKPT
 * faults; startup.c's HardFault handler then skips it and semihost_available() turns 0, so
 * the image still runs: no options, no log.
 */
#ifndef POSEAUG_QEMU_SEMIHOST_H
#define POSEAUG_QEMU_SEMIHOST_H

#include <stdint.h>

int semihost_available(void);
/* The command line into buf (NUL-terminated); its length, or -1 when there is none. */
int semihost_cmdline(char *buf, uint32_t cap);
void semihost_write(const char *text);

/* Called by the HardFault handler when the faulting instruction was a semihosting BKPT. */
void semihost_mark_unavailable(void);

#endif /* POSEAUG_QEMU_SEMIHOST_H */
