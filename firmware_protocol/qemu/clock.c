/* Device clock (TIMER0) and the 1 kHz SysTick wake-up (see clock.h). */
#include "clock.h"

#include "board.h"

#define CYCLES_PER_US (BOARD_CPU_HZ / 1000000u)

static uint32_t last_count; /* TIMER0 at the previous read (it counts down) */
static uint32_t now_us;
static uint32_t rest_cycles; /* cycles not yet a whole microsecond */

void systick_irq(void);
void systick_irq(void) {} /* a wake-up: the main loop does the work */

void clock_init(void)
{
    TIMER0_CTRL = 0;
    TIMER0_RELOAD = 0xFFFFFFFFu; /* the full range, so that differences are exact modulo 2^32 */
    TIMER0_VALUE = 0xFFFFFFFFu;
    TIMER0_CTRL = TIMER_CTRL_ENABLE;
    last_count = TIMER0_VALUE;
    now_us = 0;
    rest_cycles = 0;
    SYST_RVR = CLOCK_WAKE_US * CYCLES_PER_US - 1u;
    SYST_CVR = 0;
    SYST_CSR = SYST_CSR_ENABLE | SYST_CSR_TICKINT | SYST_CSR_CLKSOURCE;
}

uint32_t clock_us(void)
{
    uint32_t count = TIMER0_VALUE;
    uint32_t elapsed = last_count - count; /* a down-counter: modulo 2^32 across its wrap */
    last_count = count;
    now_us += elapsed / CYCLES_PER_US;
    rest_cycles += elapsed % CYCLES_PER_US;
    if (rest_cycles >= CYCLES_PER_US) {
        rest_cycles -= CYCLES_PER_US;
        now_us++;
    }
    return now_us;
}
