/* Polled CMSDK APB UART0 driver (see uart.h). */
#include "uart.h"

#include "board.h"

static uint32_t rx_overruns;

void uart_init(uint32_t baud)
{
    /* BAUDDIV = PCLK / baud, at least 16 (DDI0479C); QEMU passes the rate on to a real tty */
    UART_BAUDDIV(UART0_BASE) = BOARD_CPU_HZ / baud;
    UART_CTRL(UART0_BASE) = UART_CTRL_TX_EN | UART_CTRL_RX_EN | UART_CTRL_RX_INTEN;
    NVIC_ICPR0 = (1u << UART0_RX_IRQ) | (1u << UART0_TX_IRQ);
    NVIC_ISER0 = (1u << UART0_RX_IRQ) | (1u << UART0_TX_IRQ);
}

int uart_try_get(uint8_t *b)
{
    uint32_t state = UART_STATE(UART0_BASE);
    if (state & UART_STATE_RXOVERRUN) {
        rx_overruns++;
        UART_STATE(UART0_BASE) = UART_STATE_RXOVERRUN; /* write 1 to clear */
    }
    if (!(state & UART_STATE_RXFULL)) return 0;
    *b = (uint8_t)UART_DATA(UART0_BASE);
    return 1;
}

int uart_try_put(uint8_t b)
{
    if (UART_STATE(UART0_BASE) & UART_STATE_TXFULL) {
        /* busy: ask for the TX interrupt so WFI ends when it frees up (off again in the handler,
           or it would fire once per byte while the line keeps up) */
        UART_CTRL(UART0_BASE) |= UART_CTRL_TX_INTEN;
        return 0;
    }
    UART_DATA(UART0_BASE) = b;
    return 1;
}

uint32_t uart_rx_overruns(void) { return rx_overruns; }

/* Wake-up only: acknowledge, the main loop polls the data. */
void uart0_rx_irq(void);
void uart0_rx_irq(void) { UART_INTSTATUS(UART0_BASE) = UART_INT_RX; }
void uart0_tx_irq(void);
void uart0_tx_irq(void)
{
    UART_CTRL(UART0_BASE) &= ~UART_CTRL_TX_INTEN;
    UART_INTSTATUS(UART0_BASE) = UART_INT_TX;
}
