/* Arm semihosting calls (see semihost.h). */
#include "semihost.h"

#define SYS_WRITE0 0x04u
#define SYS_GET_CMDLINE 0x15u

static volatile int unavailable;

void semihost_mark_unavailable(void) { unavailable = 1; }
int semihost_available(void) { return !unavailable; }

/* r0 = operation, r1 = argument; the result comes back in r0 (-1 after a skipped BKPT). */
static int32_t call(uint32_t op, const void *arg)
{
    register uint32_t r0 __asm("r0") = op;
    register const void *r1 __asm("r1") = arg;
    __asm volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return (int32_t)r0;
}

int semihost_cmdline(char *buf, uint32_t cap)
{
    uint32_t block[2];
    if (unavailable || cap < 2u) return -1;
    block[0] = (uint32_t)(uintptr_t)buf;
    block[1] = cap;
    if (call(SYS_GET_CMDLINE, block) != 0 || unavailable) return -1;
    buf[cap - 1u] = '\0';
    return (int)block[1];
}

void semihost_write(const char *text)
{
    if (!unavailable) (void)call(SYS_WRITE0, text);
}
