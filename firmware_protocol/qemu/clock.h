/*
 * The device clock and the loop's pacing.
 *
 * Time: microseconds from the free-running 32-bit TIMER0 (25 MHz, wraps every 171 s), folded
 * into a running total at every read. Interrupt-counted ticks would not do: an emulator whose
 * thread is descheduled (or a busy core with interrupts off) merges SysTick interrupts, and the
 * clock would lose whole milliseconds (measured: 5 % slow under QEMU on a loaded host). The
 * uint32_t wraps every 71.6 minutes, exactly as the wire's timestamp_us does.
 *
 * Pacing: SysTick interrupts every millisecond only to wake the main loop from WFI; missing one
 * costs a millisecond of delay, never time.
 *
 * clock_us() must be called at least once per TIMER0 wrap (171 s): the main loop does, 1000
 * times a second. Not reentrant: call it from the main loop only.
 */
#ifndef POSEAUG_QEMU_CLOCK_H
#define POSEAUG_QEMU_CLOCK_H

#include <stdint.h>

#define CLOCK_WAKE_US 1000u

void clock_init(void);
uint32_t clock_us(void);

#endif /* POSEAUG_QEMU_CLOCK_H */
