"""What people read: Markdown tables, generated document sections, interface tables, figures."""
