//! The rope and impact-screen references (stub).
